# A firmware-style project that uses a generated arm through its CMake targets
# (tests/test_cmake.py): add_subdirectory of generated/<arm>, link flexarm_<arm> and
# flexarm_controller, call the IK and the controller loop in double and in float.
cmake_minimum_required(VERSION 3.13)
project(flexarm_consumer LANGUAGES C)

set(ARM "" CACHE STRING "arm name, e.g. feng3")
set(ARM_DIR "" CACHE PATH "its generated folder, e.g. generated/feng3")
if(ARM STREQUAL "" OR ARM_DIR STREQUAL "")
  message(FATAL_ERROR "give -DARM=<name> -DARM_DIR=<generated/name>")
endif()
add_subdirectory("${ARM_DIR}" arm)
string(TOUPPER "${ARM}" ARM_UPPER)

# loop.c once per precision: controller.h picks its names by FA_FLOAT
add_library(consumer_float OBJECT loop.c)
target_compile_definitions(consumer_float PRIVATE FA_FLOAT)
add_executable(consumer main.c loop.c $<TARGET_OBJECTS:consumer_float>)
foreach(t consumer_float consumer)
  target_compile_definitions(${t} PRIVATE ARM=${ARM} ARM_UPPER=${ARM_UPPER} "ARM_HEADER=\"${ARM}.h\"")
  # the object library needs the include folders of the targets the executable links
  target_include_directories(${t} PRIVATE $<TARGET_PROPERTY:flexarm_${ARM},INTERFACE_INCLUDE_DIRECTORIES>
                             $<TARGET_PROPERTY:flexarm_controller,INTERFACE_INCLUDE_DIRECTORIES>)
  flexarm_c99(${t})
endforeach()
target_link_libraries(consumer PRIVATE flexarm_${ARM} flexarm_controller)
