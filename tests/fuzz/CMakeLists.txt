# Fuzz targets (docs/fuzzing.md): each TARGET_fuzz.cpp defines LLVMFuzzerTestOneInput.
# Every build replays each target's seeds and kept regression inputs as an ordinary test
# (fuzz_TARGET_replay, label "fuzz"); the "fuzz" preset (clang, libFuzzer, ASan + UBSan) also
# builds lensroom-fuzz-TARGET, which ./lensroom fuzz runs.
file(GLOB _fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src IN LISTS _fuzz_sources)
  get_filename_component(file ${src} NAME_WE)
  string(REGEX REPLACE "_fuzz$" "" target ${file})
  set(replay fuzz_${target}_replay)
  add_executable(${replay} ${src} replay_main.cpp)
  target_compile_definitions(${replay} PRIVATE LENSROOM_FUZZ_TARGET="${target}")
  target_link_libraries(${replay} PRIVATE lensroom_server lensroom_client GTest::gtest_main lensroom_options)
  set_target_properties(${replay} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${replay} TEST_PREFIX "${target}." TEST_LIST ${replay}_TESTS
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES ENVIRONMENT "LENSROOM_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    DISCOVERY_TIMEOUT 60)
  lensroom_test_labels(${replay} fuzz cpu)
  if(LENSROOM_FUZZ)
    add_executable(lensroom-fuzz-${target} ${src})
    target_link_libraries(lensroom-fuzz-${target} PRIVATE lensroom_server lensroom_client lensroom_options)
    target_link_options(lensroom-fuzz-${target} PRIVATE -fsanitize=fuzzer)
    target_compile_definitions(lensroom-fuzz-${target} PRIVATE LENSROOM_FUZZING=1)
  endif()
endforeach()
