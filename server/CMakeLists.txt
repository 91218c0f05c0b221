# server: sessions, users, authority, scheduling, encoding, websockets, journal.
# OpenSSL: the TLS certificate and key are checked before lws sees them (server/tls.cpp).
find_package(OpenSSL REQUIRED)
file(GLOB LENSROOM_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER LENSROOM_SERVER_SOURCES EXCLUDE REGEX "/(main|replay_main)\\.cpp$")
add_library(lensroom_server STATIC ${LENSROOM_SERVER_SOURCES})
target_include_directories(lensroom_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_server
  PUBLIC lensroom_gl lensroom_io lensroom_protocol websockets_shared
         libjpeg-turbo::turbojpeg PNG::PNG Threads::Threads ZLIB::ZLIB OpenSSL::Crypto
  PRIVATE lensroom_options fmt::fmt)
lensroom_add_tool(serve main.cpp LIBS lensroom_server)
lensroom_add_tool(replay replay_main.cpp LIBS lensroom_server)
