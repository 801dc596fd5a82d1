//! What can go wrong in the renderer, in words for staff and the log.

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter (on Debian, apt-get install mesa-vulkan-drivers libvulkan1 gives a software one): {0}")]
    NoAdapter(String),
    #[error("the GPU lacks a feature the renderer needs: {0}")]
    MissingFeature(String),
    #[error("the GPU refused a device: {0}")]
    Device(String),
    #[error("reading back from the GPU failed: {0}")]
    Readback(String),
    #[error("a paint texture: {0}")]
    Paint(String),
    #[error("streaming a tree: {0}")]
    Stream(String),
    #[error(
        "the tree is too large for this GPU: its {what} need {} MiB, and {adapter} can bind {} MiB of them",
        mib(*needed),
        mib(*limit)
    )]
    TooLarge {
        what: &'static str,
        needed: u64,
        limit: u64,
        adapter: String,
    },
}

fn mib(bytes: u64) -> String {
    format!("{:.1}", bytes as f64 / (1024.0 * 1024.0))
}
