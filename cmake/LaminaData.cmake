# CGAL's data set (Debian's libcgal-demo ships it as one tarball): the real
# meshes the geometry and sim tests use. Extracted once into the build tree;
# tests get the folder as LAMINA_CGAL_MESHES.
set(LAMINA_CGAL_DATA_TARBALL "/usr/share/doc/libcgal-dev/data.tar.gz" CACHE FILEPATH
    "CGAL's data.tar.gz from the libcgal-demo package")
set(LAMINA_CGAL_MESHES "${PROJECT_BINARY_DIR}/cgal-data/data/meshes")
if(NOT EXISTS "${LAMINA_CGAL_MESHES}/elephant.off")
  if(NOT EXISTS "${LAMINA_CGAL_DATA_TARBALL}")
    message(FATAL_ERROR "CGAL data not found at ${LAMINA_CGAL_DATA_TARBALL}: install libcgal-demo (scripts/install-deps does)")
  endif()
  message(STATUS "Extracting CGAL meshes from ${LAMINA_CGAL_DATA_TARBALL}")
  file(ARCHIVE_EXTRACT INPUT "${LAMINA_CGAL_DATA_TARBALL}" DESTINATION "${PROJECT_BINARY_DIR}/cgal-data"
       PATTERNS "data/meshes/*.off")
endif()
