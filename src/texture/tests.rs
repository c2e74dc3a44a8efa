//! Unit tests of textures and uv maps.
