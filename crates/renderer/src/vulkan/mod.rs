//! Vulkan backend (owned by renderer B).
