# Every third-party library, found once. deploy/packages.txt installs them (Debian 12).
find_package(Threads REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(nlohmann_json 3.11 CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(fmt CONFIG REQUIRED)
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(glfw3 3.3 CONFIG REQUIRED)
find_package(GTest CONFIG REQUIRED)
find_package(libjpeg-turbo CONFIG REQUIRED)
# libpng: lossless stills (frames.still_codec "png") and the client's saved views.
find_package(PNG REQUIRED)
find_package(PkgConfig REQUIRED)

# libwebsockets: the plain target pulls the static library; link the shared one.
find_package(libwebsockets CONFIG REQUIRED)

# OpenImageIO through pkg-config: its CMake config lists /usr/include/opencv4, which exists only where OpenCV is installed.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)

# NIfTI: Debian's NIFTIConfig points at missing paths; link nifti2 only (it reads NIfTI-1 too).
find_path(NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI2_LIBRARY nifti2 REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
add_library(lensroom_nifti INTERFACE)
target_include_directories(lensroom_nifti SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(lensroom_nifti INTERFACE ${NIFTI2_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB m)

# GDCM (DICOM)
find_package(GDCM CONFIG REQUIRED)

# NRRD through teem, tar.gz (InVesalius) through libarchive
find_path(TEEM_INCLUDE_DIR teem/nrrd.h REQUIRED)
find_library(TEEM_LIBRARY teem REQUIRED)
find_package(LibArchive REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
