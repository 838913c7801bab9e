//! Small OS facilities every layer may use (the bottom of the stack, beside `interface`).

pub mod children;
