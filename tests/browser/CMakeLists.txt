# The storefront page in a real browser: headless Chromium (Debian's chromium)
# driven by playwright-core (installed by web/'s npm ci). Leaves the screenshot
# page.png, the downloaded program.k and knitd.log in
# ${CMAKE_CURRENT_BINARY_DIR}/output. Skipped (exit 77) only when chromium is
# missing; deploy/install-deps.sh installs it.
set(KNITD_BROWSER_MESH "${KNITD_SHARED_DIR}/meshes/gen-open-cylinder.obj" CACHE FILEPATH
    "mesh the browser test orders")
add_test(NAME knitd_browser
         COMMAND ${KNITD_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/page_test.mjs
                 --knitd $<TARGET_FILE:knitd>
                 --web ${KNITD_WEB_DIR}
                 --node-modules ${KNITD_WEB_NODE_MODULES}
                 --mesh ${KNITD_BROWSER_MESH}
                 --size 150
                 --out ${CMAKE_CURRENT_BINARY_DIR}/output)
set_tests_properties(knitd_browser PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
