//! In-process thread ranks implementing [`crate::Communicator`], for unit tests.
