"""The limits a scan file and what it declares must keep."""

#: vertices a scan may have (as ``prepare.PrepareParams.max_vertices``)
MAX_VERTICES = 3_000_000
#: faces a scan may have (a closed surface has about twice its vertices)
MAX_FACES = 4 * MAX_VERTICES
#: largest scan file read (a 3M-vertex ASCII OBJ is well below)
MAX_FILE_BYTES = 2 << 30
#: largest referenced file (glTF buffer or image, OBJ material)
MAX_REFERENCE_BYTES = 1 << 30
#: largest material library read to check its texture paths
MAX_MTL_BYTES = 16 << 20
#: coordinates beyond this magnitude are corrupt in any length unit
MAX_COORDINATE = 1e12
