//! Plots (stub; the tools work owns this file).
