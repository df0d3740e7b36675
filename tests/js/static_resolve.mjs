// The resolve hook behind static_paths.mjs.
const STATIC = new URL("../../webui/static/", import.meta.url);

export async function resolve(specifier, context, next) {
  if (specifier.startsWith("/static/")) {
    return { url: new URL(specifier.slice("/static/".length), STATIC).href, shortCircuit: true };
  }
  return next(specifier, context);
}
