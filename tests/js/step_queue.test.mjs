// @ts-check
// StepQueue, the participant page's key-press queue, without a browser (node --test).
import assert from "node:assert/strict";
import { test } from "node:test";

import { ApiError } from "/static/common.js";
import { StepQueue } from "/static/step_queue.js";

/** A fake server: steps must come with the next seq; `script` can fail given calls. */
function fakeServer({ failures = {}, doneAt = Infinity } = {}) {
  const server = { step: 0, calls: [], answers: [] };
  server.send = async (item) => {
    server.calls.push({ ...item });
    const failure = failures[server.calls.length];
    if (failure === "network") throw new TypeError("network down");
    if (failure === "lost") { // applied, but the answer never arrives
      server.step = item.seq;
      throw new TypeError("answer lost");
    }
    if (failure) throw new ApiError(failure, `HTTP ${failure}`);
    if (item.seq === server.step) return { step: item.seq, retry: true }; // a repeated seq: the stored answer
    if (item.seq !== server.step + 1) throw new ApiError(409, `expected seq ${server.step + 1}`);
    server.step = item.seq;
    return { step: item.seq, done: item.seq >= doneAt };
  };
  server.resync = async () => (server.step >= doneAt ? null : server.step + 1);
  return server;
}

function queueFor(server, firstSeq = 1) {
  const seen = { answers: [], discarded: [], fatal: [] };
  const queue = new StepQueue({
    firstSeq, send: server.send, resync: server.resync,
    onAnswer: (answer, item) => seen.answers.push([item.seq, item.action, answer.step]),
    onDiscard: (item) => seen.discarded.push(item.action),
    onFatal: (err) => seen.fatal.push(err.status),
  });
  return { queue, seen };
}

const settle = async (queue) => {
  for (let i = 0; i < 200 && (queue.busy || queue.pending); i++) await new Promise((r) => setTimeout(r, 10));
};

test("fast presses are sent one at a time, in order, each answered once", async () => {
  const server = fakeServer();
  const { queue, seen } = queueFor(server);
  for (const action of ["UP", "UP", "LEFT", "INDICATE", "DOWN"]) queue.push(action);
  await settle(queue);
  assert.deepEqual(server.calls.map((c) => c.seq), [1, 2, 3, 4, 5]);
  assert.deepEqual(seen.answers.map(([seq, action]) => [seq, action]),
    [[1, "UP"], [2, "UP"], [3, "LEFT"], [4, "INDICATE"], [5, "DOWN"]]);
  assert.equal(server.step, 5);
});

test("a network error or a lost answer re-sends the same seq, never a second step", async () => {
  const server = fakeServer({ failures: { 2: "network", 3: "lost" } });
  const { queue, seen } = queueFor(server);
  queue.push("UP");
  queue.push("RIGHT");
  queue.push("DOWN");
  await settle(queue);
  assert.deepEqual(server.calls.map((c) => [c.seq, c.action]),
    [[1, "UP"], [2, "RIGHT"], [2, "RIGHT"], [2, "RIGHT"], [3, "DOWN"]]);
  assert.equal(server.step, 3); // three presses, three steps
  assert.deepEqual(seen.answers.map(([seq]) => seq), [1, 2, 3]);
});

test("a 409 takes the server's count and renumbers what is queued", async () => {
  const server = fakeServer();
  server.step = 4; // another tab or a reload moved on meanwhile
  const { queue, seen } = queueFor(server, 2);
  queue.push("UP");
  queue.push("LEFT");
  await settle(queue);
  assert.deepEqual(seen.answers.map(([seq, action]) => [seq, action]), [[5, "UP"], [6, "LEFT"]]);
  assert.equal(server.step, 6);
});

test("the end of the episode discards later presses; a 4xx stops with onFatal", async () => {
  const done = fakeServer({ doneAt: 2 });
  const a = queueFor(done);
  for (const action of ["UP", "INDICATE", "DOWN", "DOWN"]) a.queue.push(action);
  await settle(a.queue);
  assert.equal(done.step, 2);
  assert.deepEqual(a.seen.discarded, ["DOWN", "DOWN"]);
  a.queue.push("UP");
  assert.deepEqual(a.seen.discarded, ["DOWN", "DOWN", "UP"]);

  const refused = fakeServer({ failures: { 1: 422 } });
  const b = queueFor(refused);
  b.queue.push("UP");
  b.queue.push("UP");
  await settle(b.queue);
  assert.deepEqual(b.seen.fatal, [422]);
  assert.equal(refused.step, 0);
  assert.deepEqual(b.seen.discarded, ["UP", "UP"]); // the refused press and the one behind it: neither applied
});
