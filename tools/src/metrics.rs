//! Run metrics (stub; the controller work owns this file).
