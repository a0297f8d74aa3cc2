# Every tests/**/*_test.cpp is one GoogleTest executable and one ctest entry named after its path.
file(GLOB_RECURSE soffit_test_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(f ${soffit_test_files})
  soffit_test(${f})
endforeach()

# Browser tests: headless Chromium driven by playwright-core (npm), against our outputs.
find_program(SOFFIT_NODE node)
find_program(SOFFIT_OIIOTOOL oiiotool)
if(SOFFIT_NODE AND SOFFIT_OIIOTOOL)
  add_test(NAME browser/dzi_viewer_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/dzi_viewer_test.sh
                   $<TARGET_FILE:soffit> ${SOFFIT_OIIOTOOL} ${SOFFIT_NODE})
  set_tests_properties(browser/dzi_viewer_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  add_test(NAME browser/viewer_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/viewer_test.sh
                   $<TARGET_FILE:soffit> ${SOFFIT_OIIOTOOL} ${SOFFIT_NODE})
  set_tests_properties(browser/viewer_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  add_test(NAME browser/mosaic_viewer_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/mosaic_viewer_test.sh
                   $<TARGET_FILE:soffit> ${SOFFIT_NODE})
  set_tests_properties(browser/mosaic_viewer_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()
