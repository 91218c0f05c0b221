# shaders: every *.glsl here is embedded into the lensroom_shaders library at build time, so no
# binary depends on a runtime path. renderer/gl compiles them (with variant #defines).
file(GLOB LENSROOM_GLSL CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.glsl)
set(_embedded ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
string(REPLACE ";" "|" _files_arg "${LENSROOM_GLSL}")
add_custom_command(
  OUTPUT ${_embedded}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_embedded} "-DFILES=${_files_arg}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${LENSROOM_GLSL} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding shaders" VERBATIM)
add_library(lensroom_shaders STATIC ${_embedded} ${CMAKE_CURRENT_SOURCE_DIR}/embedded.cpp)
target_include_directories(lensroom_shaders PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_shaders PRIVATE lensroom_options)
