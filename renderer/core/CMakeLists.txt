# renderer/core: datasets, transforms, lenses, regions, presets, time, transfer functions and the
# CPU reference raycaster. No GL header may be included here, and no file format library.
file(GLOB LENSROOM_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM LENSROOM_CORE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/scene_file.cpp)
add_library(lensroom_core STATIC ${LENSROOM_CORE_SOURCES})
target_include_directories(lensroom_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_core
  PUBLIC lensroom_protocol glm::glm nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE lensroom_options fmt::fmt)

# lensroom_io: files. The volume loaders (io/: NIfTI, DICOM through GDCM, NRRD through teem, image
# stacks through OpenImageIO, InVesalius archives through libarchive, DICOMweb through libcurl),
# NIfTI, image and DICOM Secondary Capture files written, and scene files (which load their
# datasets). A library apart, so that what reads no file (the renderers' tests) links none of
# these libraries.
find_package(CURL REQUIRED)
file(GLOB LENSROOM_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp)
add_library(lensroom_io STATIC ${LENSROOM_IO_SOURCES} scene_file.cpp)
target_include_directories(lensroom_io PRIVATE ${TEEM_INCLUDE_DIR})
target_link_libraries(lensroom_io
  PUBLIC lensroom_core
  PRIVATE lensroom_options lensroom_nifti gdcmMSFF PkgConfig::OIIO ${TEEM_LIBRARY}
          LibArchive::LibArchive ZLIB::ZLIB CURL::libcurl fmt::fmt)
