# Command-line tools: each lensroom-<name>.cpp here becomes build/<preset>/bin/lensroom-<name>.
file(GLOB LENSROOM_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lensroom-*.cpp)
foreach(src IN LISTS LENSROOM_TOOL_SOURCES)
  get_filename_component(stem ${src} NAME_WE)
  string(REPLACE "lensroom-" "" name ${stem})
  lensroom_add_tool(${name} ${src} LIBS lensroom_gl lensroom_io fmt::fmt CLI11::CLI11)
endforeach()
