"""Reading meshes (io.meshes) and images (io.images); writing PNGs atomically."""
