//! TEMPORARY: replaced by the model loader.

use std::path::Path;

use crate::error::{Error, Result};
use crate::scene::mesh::TriMesh;

pub fn load_model(path: &Path) -> Result<TriMesh> {
    Err(Error::decode(path, "model loading is not built yet"))
}
