# Helpers so that each part's CMakeLists stays a few lines.

# lensroom_add_tests(SOURCES ... LIBS ... LABELS ...): every *_test.cpp is a pure CPU test (label
# "cpu"), every *_gltest.cpp needs EGL (label "gl"), every *_xtest.cpp an X server (label "x11": the
# client's window tests, each under an Xvfb of its own). One executable per file, discovered by
# CTest.
function(lensroom_add_tests)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  foreach(src IN LISTS ARG_SOURCES)
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE ${ARG_LIBS} lensroom_testsupport GTest::gtest_main
                          lensroom_options)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    set(labels ${ARG_LABELS})
    if(name MATCHES "_gltest$")
      list(APPEND labels gl)
    elseif(name MATCHES "_xtest$")
      list(APPEND labels x11)
    else()
      list(APPEND labels cpu)
    endif()
    gtest_discover_tests(${name}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      PROPERTIES LABELS "${labels}" ENVIRONMENT "LENSROOM_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      DISCOVERY_TIMEOUT 60)
  endforeach()
endfunction()

# lensroom_add_tool(<name> <source> LIBS ...): an executable build/<preset>/bin/lensroom-<name>,
# which ./lensroom <name> runs.
function(lensroom_add_tool name src)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(lensroom-${name} ${src})
  target_link_libraries(lensroom-${name} PRIVATE ${ARG_LIBS} lensroom_options)
endfunction()
