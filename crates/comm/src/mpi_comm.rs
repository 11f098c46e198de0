//! MPI implementation of [`crate::Communicator`] over rsmpi.
