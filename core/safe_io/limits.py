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
#: bytes of a PLY header searched for ``end_header`` (a scanner's header is a few hundred)
MAX_PLY_HEADER_BYTES = 1 << 20
#: items a binary PLY list may declare (a scan's polygons have 3 or 4; more is corrupt data)
MAX_PLY_LIST = 64
#: levels FBX records may nest (an exporter's tree is under 10 deep; more is corrupt or hostile)
MAX_FBX_DEPTH = 64
#: bytes of glTF JSON read to list a scan's inputs (a scan's JSON is a few kB)
MAX_GLTF_JSON_BYTES = 64 << 20
#: bytes per read call of a scan file
READ_CHUNK_BYTES = 1 << 26
