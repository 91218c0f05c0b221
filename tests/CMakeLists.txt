# Test tiers by file name: *_test.cpp is pure CPU, *_gltest.cpp needs an EGL context, *_xtest.cpp
# an X server (cmake/LensroomTargets.cmake). Each folder holds the tests of one part and links that
# part; the scene builders, the stress and sculpt cases and the server child process they share
# with the benchmarks are the test kit (testkit/).
add_library(lensroom_testsupport STATIC support/test_support.cpp)
target_include_directories(lensroom_testsupport PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_testsupport PUBLIC GTest::gtest PRIVATE lensroom_options)

macro(lensroom_tests_in dir)
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_gltest.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_xtest.cpp)
  if(_srcs)
    lensroom_add_tests(SOURCES ${_srcs} LIBS ${ARGN} LABELS ${dir})
  endif()
endmacro()

# The sources against .clang-format: the fast check, first in the list.
add_test(NAME format.clang_format COMMAND ${PROJECT_SOURCE_DIR}/deploy/check-format.sh)
set_tests_properties(format.clang_format PROPERTIES LABELS "cpu;format")

lensroom_tests_in(protocol lensroom_protocol)
lensroom_tests_in(core lensroom_core lensroom_testkit)
# The core tests that read or write files (volumes, scene files, the stress cases, images) link the
# loaders; the others link none of their libraries (GDCM, OpenImageIO, teem, libarchive).
foreach(test birdseye_test image_test io_budget_test io_corrupt_test io_dicom_test io_dicomweb_test
             io_formats_test io_inv3_test io_nifti_test label_at_test label_table_test
             phantom_scenes_test scene_file_test scenes_test stress_numerics_test
             stress_regions_test stress_scene_values_test stress_scenes_test stress_time_test)
  target_link_libraries(${test} PRIVATE lensroom_testkit_io)
endforeach()
# The DICOMweb tests talk to a real Orthanc through libcurl and read stored objects back with GDCM.
find_package(CURL REQUIRED)
target_link_libraries(io_dicomweb_test PRIVATE CURL::libcurl gdcmMSFF)
lensroom_tests_in(gl lensroom_gl lensroom_testkit_io)
# The server's end-to-end tests talk to it through the client's WebSocket connection.
lensroom_tests_in(server lensroom_server lensroom_client lensroom_testkit)
# store_view against a real Orthanc (the same fixture as io_dicomweb_test).
target_link_libraries(store_view_test PRIVATE CURL::libcurl gdcmMSFF)
# The client's end-to-end tests start a real server on loopback; the screenshot check reads the X
# root window through Xlib.
find_package(X11 REQUIRED)
lensroom_tests_in(client lensroom_client lensroom_server X11::X11)
# The deploy kit's systemd unit, checked by systemd-analyze verify ...
add_test(NAME deploy.systemd_verify
         COMMAND ${PROJECT_SOURCE_DIR}/tests/deploy/systemd-verify.sh $<TARGET_FILE:lensroom-serve>)
set_tests_properties(deploy.systemd_verify PROPERTIES LABELS "cpu;deploy")
# ... and its Kubernetes overlay, built by kubectl kustomize (skipped without kubectl).
add_test(NAME deploy.k8s_kustomize COMMAND ${PROJECT_SOURCE_DIR}/tests/deploy/k8s-check.sh)
set_tests_properties(deploy.k8s_kustomize PROPERTIES LABELS "cpu;deploy" SKIP_RETURN_CODE 77)
# ... and a real lensroom-serve as the operators' tools see it: /readyz during a slow load, and
# /metrics while a client moves, parsed by the Prometheus project's parser.
add_test(NAME deploy.metrics_scrape
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/deploy/metrics_scrape.py
                 $<TARGET_FILE:lensroom-serve> $<TARGET_FILE:lensroom-phantom>)
set_tests_properties(deploy.metrics_scrape PROPERTIES LABELS "cpu;deploy")
# The browser viewer in Debian's headless chromium, over the DevTools protocol.
lensroom_tests_in(web lensroom_server lensroom_client lensroom_testkit)
add_subdirectory(fuzz)
