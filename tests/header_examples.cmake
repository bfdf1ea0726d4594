# The usage examples in the headers' comments, compiled (included by tests/CMakeLists.txt): a
# header's example is the comment block after a line
#   // Example (compiled by tests/header_examples.cmake):
# up to the first line that is not a comment: its lines `//   code` (three spaces after //) are
# code and `//` alone is a blank line; a `//` line with text at less than three spaces ends it.
# Each example is written to ${CMAKE_CURRENT_BINARY_DIR}/header_examples/<header>.<k>.cc after
# `#include "<header>"`, and compiled into the object library header_examples (linked against
# everything, with the project's warnings): an example that stops compiling fails the build. An
# example is whole declarations (functions), so it needs no names from outside itself. A header
# with an example is a configure dependency (an edit re-extracts it); a header that gains its
# first example is seen at the next configure (a fresh build, as CI's, always is).
set(_out ${CMAKE_CURRENT_BINARY_DIR}/header_examples)
file(GLOB_RECURSE _headers CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/core/*.h ${PROJECT_SOURCE_DIR}/bench/*.h ${PROJECT_SOURCE_DIR}/solvers/*.h
  ${PROJECT_SOURCE_DIR}/problems/*.h ${PROJECT_SOURCE_DIR}/cli/*.h)
set(_marker "// Example (compiled by tests/header_examples.cmake):")
set(_sources "")
foreach(_h IN LISTS _headers)
  set(_k 0)
  # Read whole and walked with string(FIND): C++ is full of semicolons, which a CMake list
  # would split at.
  file(READ ${PROJECT_SOURCE_DIR}/${_h} _text)
  string(FIND "${_text}" "${_marker}" _at)
  while(NOT _at EQUAL -1)
    string(LENGTH "${_marker}" _ml)
    math(EXPR _at "${_at} + ${_ml} + 1")
    string(SUBSTRING "${_text}" ${_at} -1 _text)
    set(_code "")
    while(TRUE)
      string(FIND "${_text}" "\n" _eol)
      if(_eol EQUAL -1)
        break()
      endif()
      string(SUBSTRING "${_text}" 0 ${_eol} _line)
      if(_line STREQUAL "//")
        string(APPEND _code "\n")
      elseif(_line MATCHES "^//   ")
        string(SUBSTRING "${_line}" 5 -1 _c)
        string(APPEND _code "${_c}\n")
      else()
        break()
      endif()
      math(EXPR _eol "${_eol} + 1")
      string(SUBSTRING "${_text}" ${_eol} -1 _text)
    endwhile()
    if(NOT _code MATCHES "[^ \n]")
      message(FATAL_ERROR "${_h}: an example marker with no code after it")
    endif()
    string(REPLACE "/" "_" _name ${_h})
    set(_file ${_out}/${_name}.${_k}.cc)
    file(WRITE ${_file}.new "// From ${_h} (tests/header_examples.cmake).\n#include \"${_h}\"\n\n${_code}")
    file(COPY_FILE ${_file}.new ${_file} ONLY_IF_DIFFERENT)
    file(REMOVE ${_file}.new)
    list(APPEND _sources ${_file})
    # An edit of the header re-extracts its examples at the next build.
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${_h})
    math(EXPR _k "${_k} + 1")
    string(FIND "${_text}" "${_marker}" _at)
  endwhile()
endforeach()
if(NOT _sources)
  message(FATAL_ERROR "tests/header_examples.cmake: no header has an example")
endif()
add_library(header_examples OBJECT ${_sources})
target_compile_options(header_examples PRIVATE ${KINBENCH_WARNINGS})
target_include_directories(header_examples PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(header_examples PRIVATE kinbench_harness)
