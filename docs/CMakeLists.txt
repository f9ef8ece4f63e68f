# The API reference (Doxygen): `cmake --build build --target doc` writes build/doc/html/.
# Optional: without doxygen the target is not defined and the rest of the project is unaffected.
# Not part of `all` and not needed by the tests.
find_package(Doxygen QUIET)
if(DOXYGEN_FOUND)
  option(CANNULA_DOC_LIST_UNDOCUMENTED
    "doc target: warn about every undocumented public entity (and leave it out of the pages)" OFF)
  if(CANNULA_DOC_LIST_UNDOCUMENTED)
    set(CANNULA_DOC_EXTRACT_ALL NO)
  else()
    set(CANNULA_DOC_EXTRACT_ALL YES)
  endif()
  set(CANNULA_DOC_OUTPUT_DIR ${PROJECT_BINARY_DIR}/doc)
  configure_file(Doxyfile.in ${CMAKE_CURRENT_BINARY_DIR}/Doxyfile @ONLY)
  add_custom_target(doc
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CANNULA_DOC_OUTPUT_DIR}
    COMMAND Doxygen::doxygen ${CMAKE_CURRENT_BINARY_DIR}/Doxyfile
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    COMMENT "Doxygen: API reference in ${CANNULA_DOC_OUTPUT_DIR}/html/index.html"
    VERBATIM)
else()
  message(STATUS "doxygen not found: the `doc` target (API reference) is not defined")
endif()
