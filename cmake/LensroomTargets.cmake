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
    gtest_discover_tests(${name} TEST_LIST ${name}_TESTS
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      PROPERTIES ENVIRONMENT "LENSROOM_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      DISCOVERY_TIMEOUT 60)
    lensroom_test_labels(${name} ${labels})
  endforeach()
endfunction()

# lensroom_test_labels(<target> <label>...): the labels of every test gtest_discover_tests found in
# <target> (called with TEST_LIST <target>_TESTS). Not through its PROPERTIES: a list passed there
# reaches the discovery script split, which keeps the first label and loses the rest (and the
# properties after them).
function(lensroom_test_labels target)
  set(file ${CMAKE_CURRENT_BINARY_DIR}/${target}_labels.cmake)
  file(WRITE ${file} "if(${target}_TESTS)\n"
       "  set_tests_properties(\${${target}_TESTS} PROPERTIES LABELS \"${ARGN}\")\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${file})
endfunction()

# lensroom_add_tool(<name> <source> LIBS ...): an executable build/<preset>/bin/lensroom-<name>,
# which ./lensroom <name> runs, installed to <prefix>/bin.
function(lensroom_add_tool name src)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(lensroom-${name} ${src})
  target_link_libraries(lensroom-${name} PRIVATE ${ARG_LIBS} lensroom_options)
  # `cmake --install build/<preset>` puts every program in <prefix>/bin (deploy/systemd/).
  install(TARGETS lensroom-${name} RUNTIME DESTINATION bin)
endfunction()
