// @ts-check
// `node --import ./tests/js/static_paths.mjs`: the pages import "/static/x.js" (the server's
// path); here that resolves to webui/static/x.js, so the modules are tested as shipped.
import { register } from "node:module";

register("./static_resolve.mjs", import.meta.url);
