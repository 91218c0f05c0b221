# renderer/gl: EGL context, textures, shaders, the fast raycaster.
file(GLOB LENSROOM_GL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(lensroom_gl STATIC ${LENSROOM_GL_SOURCES})
target_include_directories(lensroom_gl PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(lensroom_gl PUBLIC GL_GLEXT_PROTOTYPES EGL_EGLEXT_PROTOTYPES)
target_link_libraries(lensroom_gl
  PUBLIC lensroom_core lensroom_shaders OpenGL::OpenGL OpenGL::EGL
  PRIVATE lensroom_options fmt::fmt)
