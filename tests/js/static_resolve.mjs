// @ts-check
// The resolve hook behind static_paths.mjs.
const STATIC = new URL("../../webui/static/", import.meta.url);

/**
 * @param {string} specifier
 * @param {import("node:module").ResolveHookContext} context
 * @param {Parameters<import("node:module").ResolveHook>[2]} next the next hook in the chain
 * @returns {Promise<import("node:module").ResolveFnOutput>}
 */
export async function resolve(specifier, context, next) {
  if (specifier.startsWith("/static/")) {
    return { url: new URL(specifier.slice("/static/".length), STATIC).href, shortCircuit: true };
  }
  return next(specifier, context);
}
