# lamina_view: the live view's files embedded into the binary with .incbin.
# three.js comes from node_modules/ (npm ci against package-lock.json, run by
# scripts/install-deps); only the files the page imports are embedded.
set(_view_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_three ${_view_dir}/node_modules/three)
if(NOT EXISTS ${_three}/build/three.module.js)
  message(FATAL_ERROR "three.js is not installed in ${_view_dir}/node_modules: run scripts/install-deps (npm ci)")
endif()

# url path | file | content type
set(_assets
  "/|${_view_dir}/index.html|text/html"
  "/view/app.js|${_view_dir}/app.js|text/javascript"
  "/view/ply.js|${_view_dir}/ply.js|text/javascript"
  "/view/format.js|${_view_dir}/format.js|text/javascript"
  "/view/controls.js|${_view_dir}/controls.js|text/javascript"
  "/view/mesh_worker.js|${_view_dir}/mesh_worker.js|text/javascript"
  "/view/style.css|${_view_dir}/style.css|text/css"
  "/view/three/three.module.js|${_three}/build/three.module.js|text/javascript"
  "/view/three/three.core.js|${_three}/build/three.core.js|text/javascript"
  "/view/three/addons/controls/OrbitControls.js|${_three}/examples/jsm/controls/OrbitControls.js|text/javascript"
  "/view/three/addons/loaders/PLYLoader.js|${_three}/examples/jsm/loaders/PLYLoader.js|text/javascript"
)

set(_asm "")
set(_table "")
set(_depends "")
set(_i 0)
foreach(_entry IN LISTS _assets)
  string(REPLACE "|" ";" _fields "${_entry}")
  list(GET _fields 0 _url)
  list(GET _fields 1 _file)
  list(GET _fields 2 _type)
  list(APPEND _depends ${_file})
  string(APPEND _asm "    \".balign 16\\n lamina_view_${_i}:\\n .incbin \\\"${_file}\\\"\\n lamina_view_${_i}_end:\\n .byte 0\\n\"\n")
  string(APPEND _table "extern \"C\" const char lamina_view_${_i}[], lamina_view_${_i}_end[];\n")
  string(APPEND _rows "    {\"${_url}\", \"${_type}; charset=utf-8\", lamina_view_${_i}, lamina_view_${_i}_end},\n")
  math(EXPR _i "${_i} + 1")
endforeach()
configure_file(assets_embed.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/assets_embed.cpp @ONLY)

lamina_add_library(lamina_view SOURCES ${CMAKE_CURRENT_BINARY_DIR}/assets_embed.cpp)
# Rebuild when an embedded file changes (.incbin is invisible to the dependency scanner).
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/assets_embed.cpp PROPERTIES OBJECT_DEPENDS "${_depends}")
