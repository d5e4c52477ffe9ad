//! The `bodyload.provenance` metadata record every output carries (schema
//! `schemas/metadata/bodyload.provenance.schema.json`).

use std::collections::BTreeMap;
use std::path::Path;

use crate::{Error, Result};

/// What made an output file. No clock time is recorded, so the same input and options give
/// the same bytes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Provenance {
    /// The command line's arguments, program name first.
    pub command_line: Vec<String>,
    /// Every option's effective value (defaults included), option name → value as text.
    pub options: BTreeMap<String, String>,
    /// The input file's name (no folder) and size in bytes.
    pub input_file: Option<String>,
    pub input_size_bytes: Option<u64>,
    /// Model variant and SHA-256 of the model data (hex), from later stages.
    pub model_variant: Option<String>,
    pub model_hash: Option<String>,
}

impl Provenance {
    /// Provenance for a command line.
    pub fn new(command_line: impl IntoIterator<Item = impl Into<String>>) -> Self {
        Provenance {
            command_line: command_line.into_iter().map(Into::into).collect(),
            ..Provenance::default()
        }
    }

    /// Record the input file's name (without its folder, so the record does not depend on
    /// where the file lies) and size.
    pub fn with_input(mut self, input: &Path) -> Result<Self> {
        let meta = std::fs::metadata(input).map_err(|e| Error::io(input, e))?;
        self.input_file = Some(
            input
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| input.display().to_string()),
        );
        self.input_size_bytes = Some(meta.len());
        Ok(self)
    }

    /// Set an option's effective value.
    pub fn option(mut self, name: &str, value: impl ToString) -> Self {
        self.options.insert(name.to_string(), value.to_string());
        self
    }

    /// The metadata record's key/value map.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("bodyload_version".into(), crate::VERSION.to_string());
        m.insert(
            "command_line".into(),
            serde_json::Value::from(self.command_line.clone()).to_string(),
        );
        m.insert(
            "options".into(),
            serde_json::to_string(&self.options).unwrap_or_default(),
        );
        if let Some(f) = &self.input_file {
            m.insert("input_file".into(), f.clone());
        }
        if let Some(n) = self.input_size_bytes {
            m.insert("input_size_bytes".into(), n.to_string());
        }
        if let Some(v) = &self.model_variant {
            m.insert("model_variant".into(), v.clone());
        }
        if let Some(h) = &self.model_hash {
            m.insert("model_hash".into(), h.clone());
        }
        m
    }
}

impl super::OutputWriter {
    /// Write the `bodyload.provenance` record.
    pub fn add_provenance(&mut self, p: &Provenance) -> Result<()> {
        self.add_metadata(super::schema::PROVENANCE, p.to_metadata())
    }
}
