# client: GLFW window, input, decoding. Depends on protocol only.
file(GLOB LENSROOM_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER LENSROOM_CLIENT_SOURCES EXCLUDE REGEX "/main\\.cpp$")
# OpenIGTLink (tracker input): Debian's config sets only variables; headers as SYSTEM (they do not
# pass the project's warnings). stb_easy_font (HUD text) from libstb-dev.
find_path(OPENIGTLINK_INCLUDE_DIR igtlTransformMessage.h PATH_SUFFIXES openigtlink REQUIRED)
find_library(OPENIGTLINK_LIBRARY OpenIGTLink PATHS /usr/lib REQUIRED)
find_path(STB_INCLUDE_DIR stb/stb_easy_font.h REQUIRED)
add_library(lensroom_client STATIC ${LENSROOM_CLIENT_SOURCES})
target_include_directories(lensroom_client PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(lensroom_client SYSTEM PUBLIC ${OPENIGTLINK_INCLUDE_DIR} ${STB_INCLUDE_DIR})
target_compile_definitions(lensroom_client PUBLIC GL_GLEXT_PROTOTYPES)
target_link_libraries(lensroom_client
  PUBLIC lensroom_protocol glfw OpenGL::OpenGL websockets_shared libjpeg-turbo::turbojpeg PNG::PNG
         Threads::Threads
         ${OPENIGTLINK_LIBRARY}
  PRIVATE lensroom_options)
lensroom_add_tool(client main.cpp LIBS lensroom_client)
# lensroom-meeting: the headless demo's scripted meeting (client/meeting/); the contact sheet is
# drawn with OpenImageIO, linked here only (the client library stays protocol + GLFW + TurboJPEG).
file(GLOB LENSROOM_MEETING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/meeting/*.cpp)
list(FILTER LENSROOM_MEETING_SOURCES EXCLUDE REGEX "/main\\.cpp$")
lensroom_add_tool(meeting meeting/main.cpp LIBS lensroom_client PkgConfig::OIIO)
target_sources(lensroom-meeting PRIVATE ${LENSROOM_MEETING_SOURCES})
