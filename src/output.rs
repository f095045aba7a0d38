//! The run folder: CSV files flushed as they are written, atomic rewrites,
//! and `meta.json`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// A CSV file written line by line and flushed after each line, so that a
/// killed run keeps every row it measured.
pub struct CsvFile {
    w: BufWriter<File>,
}

impl CsvFile {
    /// Create the file with a comment line (units) and a header.
    pub fn create(path: &Path, comment: &str, header: &str) -> std::io::Result<Self> {
        let mut w = BufWriter::new(File::create(path)?);
        writeln!(w, "{comment}")?;
        writeln!(w, "{header}")?;
        w.flush()?;
        Ok(Self { w })
    }
    /// Append one line and flush.
    pub fn line(&mut self, s: &str) {
        let _ = writeln!(self.w, "{s}");
        let _ = self.w.flush();
    }
}

/// Write a file through a temporary and a rename.
pub fn write_atomic(path: &Path, contents: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}
