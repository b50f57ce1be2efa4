//! What can go wrong with a bag: reading, writing or recording one.

/// What can go wrong with a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP library refused a record.
    #[error("MCAP: {0}")]
    Mcap(String),
    /// The bag is not in a form this reader understands.
    #[error("{0}")]
    Format(String),
    /// DDS (RustDDS / ros2-client) failed.
    #[error("DDS: {0}")]
    Dds(String),
}

impl BagError {
    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        BagError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

impl From<mcap::McapError> for BagError {
    fn from(e: mcap::McapError) -> Self {
        BagError::Mcap(e.to_string())
    }
}
