# Assembles the dashboard's document root in the build tree: web/ as it is, plus uPlot's
# distribution files from node_modules (installed by `npm ci` from package-lock.json; the page
# loads nothing from anywhere else). Run as: cmake -DSRC=<repo> -DDST=<build>/web -P this.
set(uplot "${SRC}/node_modules/uplot/dist")
if(NOT EXISTS "${uplot}/uPlot.iife.min.js")
  message(FATAL_ERROR "node_modules/uplot is missing: run `npm ci` in ${SRC} "
                      "(scripts/install-deps.sh does it)")
endif()
file(REMOVE_RECURSE "${DST}")
file(COPY "${SRC}/web/" DESTINATION "${DST}")
file(COPY "${uplot}/uPlot.iife.min.js" "${uplot}/uPlot.min.css" DESTINATION "${DST}/vendor")
file(COPY "${SRC}/node_modules/uplot/LICENSE" DESTINATION "${DST}/vendor")
