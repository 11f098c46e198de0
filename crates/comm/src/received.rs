//! A received message: bytes the caller owns, or bytes a transport lends until dropped.

use std::ops::Deref;

/// Memory a transport lends to the receiver of a message (e.g. a block of the sender's shared
/// segment); dropping it gives the memory back.
pub trait Lent: Send + Sync {
    /// The message.
    fn bytes(&self) -> &[u8];
}

/// A received message, read through `Deref<Target = [u8]>`.
pub struct Received(Inner);

enum Inner {
    Owned(Vec<u8>),
    Lent(Box<dyn Lent>),
}

impl Received {
    /// A message lent by a transport.
    pub fn lent(bytes: Box<dyn Lent>) -> Received {
        Received(Inner::Lent(bytes))
    }

    /// Whether the bytes are lent (dropping the message gives them back to the transport).
    pub fn is_lent(&self) -> bool {
        matches!(self.0, Inner::Lent(_))
    }

    /// The message as an owned buffer: taken as it is when owned, copied out when lent.
    pub fn into_vec(self) -> Vec<u8> {
        match self.0 {
            Inner::Owned(v) => v,
            Inner::Lent(l) => l.bytes().to_vec(),
        }
    }

    /// The owned buffer, if the message is owned (for reuse); `None` for lent bytes.
    pub fn into_owned(self) -> Option<Vec<u8>> {
        match self.0 {
            Inner::Owned(v) => Some(v),
            Inner::Lent(_) => None,
        }
    }
}

impl From<Vec<u8>> for Received {
    fn from(v: Vec<u8>) -> Received {
        Received(Inner::Owned(v))
    }
}

impl Deref for Received {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        match &self.0 {
            Inner::Owned(v) => v,
            Inner::Lent(l) => l.bytes(),
        }
    }
}

impl std::fmt::Debug for Received {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Received")
            .field("len", &self.len())
            .field("lent", &self.is_lent())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;

    struct Block(Vec<u8>, Arc<AtomicUsize>);

    impl Lent for Block {
        fn bytes(&self) -> &[u8] {
            &self.0
        }
    }

    impl Drop for Block {
        fn drop(&mut self) {
            self.1.fetch_add(1, Ordering::SeqCst);
        }
    }

    #[test]
    fn owned_and_lent_read_alike_and_lent_is_given_back() {
        let owned = Received::from(vec![1u8, 2, 3]);
        assert!(!owned.is_lent());
        assert_eq!(&owned[..], &[1, 2, 3]);
        assert_eq!(owned.into_owned(), Some(vec![1, 2, 3]));

        let back = Arc::new(AtomicUsize::new(0));
        let lent = Received::lent(Box::new(Block(vec![7, 8], Arc::clone(&back))));
        assert!(lent.is_lent());
        assert_eq!(&lent[..], &[7, 8]);
        assert_eq!(lent.into_vec(), vec![7, 8]);
        assert_eq!(back.load(Ordering::SeqCst), 1);
        let lent = Received::lent(Box::new(Block(vec![9], Arc::clone(&back))));
        assert_eq!(lent.into_owned(), None);
        assert_eq!(back.load(Ordering::SeqCst), 2);
    }
}
