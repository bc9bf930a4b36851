# The storefront page served by knitd at / (server/static_files.hpp): the
# page's own files and three.js, vendored from the npm package `three` by
# vendor.mjs into ${CMAKE_BINARY_DIR}/web (beside bin/, where knitd looks by
# default). `npm ci` runs in the build tree (web-npm/), from the committed
# package-lock.json; the source tree gets no node_modules. The page needs no
# network once built. playwright-core (tests/browser/) comes from the same install.
find_program(KNITD_NPM npm REQUIRED)
find_program(KNITD_NODE node REQUIRED)

set(KNITD_WEB_NPM_DIR ${CMAKE_BINARY_DIR}/web-npm)
set(KNITD_WEB_NODE_MODULES ${KNITD_WEB_NPM_DIR}/node_modules CACHE INTERNAL "npm packages of web/")
set(KNITD_WEB_DIR ${CMAKE_BINARY_DIR}/web CACHE INTERNAL "the built web page")

add_custom_command(
  OUTPUT ${KNITD_WEB_NPM_DIR}/npm-ci.stamp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${KNITD_WEB_NPM_DIR}
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/package.json
          ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json ${KNITD_WEB_NPM_DIR}/
  COMMAND ${KNITD_NPM} ci --no-audit --no-fund --loglevel=error
  COMMAND ${CMAKE_COMMAND} -E touch ${KNITD_WEB_NPM_DIR}/npm-ci.stamp
  WORKING_DIRECTORY ${KNITD_WEB_NPM_DIR}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
  COMMENT "npm ci (web/: three, playwright-core)"
  VERBATIM)

set(_page index.html app.js style.css)
set(_page_out)
foreach(f ${_page})
  list(APPEND _page_out ${KNITD_WEB_DIR}/${f})
  add_custom_command(
    OUTPUT ${KNITD_WEB_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${KNITD_WEB_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f}
    VERBATIM)
endforeach()

add_custom_command(
  OUTPUT ${KNITD_WEB_DIR}/vendor/three/VERSION.txt
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${KNITD_WEB_DIR}/vendor
  COMMAND ${KNITD_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/vendor.mjs ${KNITD_WEB_NODE_MODULES} ${KNITD_WEB_DIR}
  DEPENDS ${KNITD_WEB_NPM_DIR}/npm-ci.stamp ${CMAKE_CURRENT_SOURCE_DIR}/vendor.mjs
  COMMENT "three.js into ${KNITD_WEB_DIR}/vendor"
  VERBATIM)

add_custom_target(knitd_web ALL DEPENDS ${_page_out} ${KNITD_WEB_DIR}/vendor/three/VERSION.txt)
# `ninja knitd` brings its page along.
if(TARGET knitd)
  add_dependencies(knitd knitd_web)
endif()

install(DIRECTORY ${KNITD_WEB_DIR}/ DESTINATION share/knitd/web)
