# Benchmarks: each bench/*.cpp is build/<preset>/bin/lensroom-bench-<name>; they print time next
# to error. ./lensroom bench NAME runs one.
file(GLOB LENSROOM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS LENSROOM_BENCH_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  lensroom_add_tool(bench-${name} ${src} LIBS lensroom_gl lensroom_testkit_io fmt::fmt CLI11::CLI11)
endforeach()
# The server under load drives a real lensroom-serve through the client's own connection.
foreach(name server_load live soak)
  target_link_libraries(lensroom-bench-${name} PRIVATE lensroom_server lensroom_client)
  add_dependencies(lensroom-bench-${name} lensroom-serve)
endforeach()
# The variants' first-time costs over the server's reachable set.
target_link_libraries(lensroom-bench-shaders PRIVATE lensroom_server)
