//! Cross-crate and mpirun integration tests live in tests/ and src/bin/.
