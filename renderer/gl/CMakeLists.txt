# renderer/gl: EGL context, textures, shaders, the fast raycaster.
# The shader variants and their source assembly need no GL (no header, no context): a library of
# their own, which the CPU tests and the GLSL validation check use as renderer/gl does.
set(LENSROOM_GL_VARIANT_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/shader_source.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/variant_plan.cpp)
add_library(lensroom_gl_variants STATIC ${LENSROOM_GL_VARIANT_SOURCES})
target_include_directories(lensroom_gl_variants PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_gl_variants
  PUBLIC lensroom_core lensroom_shaders
  PRIVATE lensroom_options fmt::fmt)

file(GLOB LENSROOM_GL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM LENSROOM_GL_SOURCES ${LENSROOM_GL_VARIANT_SOURCES})
add_library(lensroom_gl STATIC ${LENSROOM_GL_SOURCES})
target_include_directories(lensroom_gl PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(lensroom_gl PUBLIC GL_GLEXT_PROTOTYPES EGL_EGLEXT_PROTOTYPES)
target_link_libraries(lensroom_gl
  PUBLIC lensroom_core lensroom_shaders lensroom_gl_variants OpenGL::OpenGL OpenGL::EGL
  PRIVATE lensroom_options fmt::fmt)
