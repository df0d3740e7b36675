// @ts-check
// The pages' one retry rule (common.js), without a browser.
import assert from "node:assert/strict";
import { test } from "node:test";

import { ApiError, backoffMs, withRetry } from "/static/common.js";

test("backoff doubles from 200 ms and stops at 3 s", () => {
  assert.deepEqual([0, 1, 2, 3, 4, 5, 9].map(backoffMs), [200, 400, 800, 1600, 3000, 3000, 3000]);
});

test("network errors and 5xx are retried, a 4xx is final, and the tries are bounded", async () => {
  let calls = 0;
  const retried = [];
  const flaky = async () => {
    calls += 1;
    if (calls === 1) throw new TypeError("network down");
    if (calls === 2) throw new ApiError(503, "busy");
    return "ok";
  };
  assert.equal(await withRetry(flaky, { onRetry: (attempt) => retried.push(attempt) }), "ok");
  assert.deepEqual(retried, [0, 1]);

  let refused = 0;
  await assert.rejects(withRetry(async () => { refused += 1; throw new ApiError(422, "bad"); }), { status: 422 });
  assert.equal(refused, 1);

  let down = 0;
  await assert.rejects(withRetry(async () => { down += 1; throw new TypeError("down"); }, { attempts: 2 }));
  assert.equal(down, 2);
});
