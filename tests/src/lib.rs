//! Host hardware-in-the-loop style tests live in `tests/tests/`.
