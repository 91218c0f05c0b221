cmake_minimum_required(VERSION 3.25)
project(lensroom VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

if(DEFINED ENV{CI} AND "$ENV{CI}" STREQUAL "true")
  set(_werror_default ON)
else()
  set(_werror_default OFF)
endif()
option(LENSROOM_WERROR "Treat warnings as errors (on under CI=true)" ${_werror_default})
set(LENSROOM_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")
option(LENSROOM_FUZZ "Build the libFuzzer executables (clang only: the fuzz preset)" OFF)

# Warnings and sanitizers for the project's own targets only (not for imported ones).
add_library(lensroom_options INTERFACE)
target_compile_options(lensroom_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wunused
                       -Woverloaded-virtual -Wnull-dereference -Wimplicit-fallthrough)
if(LENSROOM_WERROR)
  target_compile_options(lensroom_options INTERFACE -Werror)
endif()
if(LENSROOM_SANITIZE)
  target_compile_options(lensroom_options INTERFACE -fsanitize=${LENSROOM_SANITIZE}
                         -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(lensroom_options INTERFACE -fsanitize=${LENSROOM_SANITIZE})
endif()
if(LENSROOM_FUZZ)
  # Coverage for libFuzzer in every project object; the fuzz executables link the fuzzer itself.
  target_compile_options(lensroom_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

include(cmake/Dependencies.cmake)

enable_testing()
include(GoogleTest)
include(cmake/LensroomTargets.cmake)

# Dependencies point one way: protocol <- renderer/core <- renderer/gl <- server; client -> protocol.
# renderer/core also builds lensroom_io (the files: loaders, scene files, images) on the core, which
# the server, the tools and the tests that read files link.
add_subdirectory(protocol)
add_subdirectory(renderer/core)
add_subdirectory(shaders)
add_subdirectory(renderer/gl)
add_subdirectory(renderer/tools)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(testkit)
add_subdirectory(tests)
add_subdirectory(bench)
