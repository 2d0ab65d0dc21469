//! Mesh files (OBJ, STL, glTF/GLB) and generated meshes: loading, validation, repair.
