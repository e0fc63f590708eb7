//! Printing that never ends a run: `println!` and `eprintln!` panic when
//! their stream is gone (`fnnpid run … | head`, a launcher killed with its
//! pipes, a terminal closed), and a panic there loses what the process had
//! still to do (stop its children in order, write `timing.json`). These
//! macros write the same text and drop the error: a reader that went away
//! loses the line, not the run. Every process binary prints through them.

/// `print!` that ignores a closed stdout.
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout().lock(), $($t)*);
    }};
}

/// `println!` that ignores a closed stdout.
#[macro_export]
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

/// `eprintln!` that ignores a closed stderr.
#[macro_export]
macro_rules! errln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($t)*);
    }};
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_macros_format_like_the_std_ones() {
        // Nothing to assert on a stream but that they expand and run; the
        // closed-stream behaviour is tested with a real pipe in
        // tests/tests/cross_process (a launcher whose reader went away).
        let x = 3;
        crate::out!("{x}");
        crate::outln!();
        crate::outln!("{x} {}", x + 1);
        crate::errln!("{x:>4}");
    }
}
