# testkit: what the tests and the benchmarks share: in-memory scene builders (scenes.h), the
# sculpt cases (sculpt_cases.h), a real lensroom-serve as a child process (server_process.h) and
# the stress cases (stress_cases.h). No gtest here, so the benchmarks use it too.
add_library(lensroom_testkit STATIC server_process.cpp)
target_include_directories(lensroom_testkit PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_testkit PUBLIC lensroom_core PRIVATE lensroom_options)
# The stress cases are scene files with their datasets: the part of the kit that loads files, apart
# so that the kit's other users do not link the loaders.
add_library(lensroom_testkit_io INTERFACE)
target_link_libraries(lensroom_testkit_io INTERFACE lensroom_testkit lensroom_io)
