// @ts-check
// draw.js, the pages' one palette and drawing module, without a browser (node --test):
// a fake 2D context records each call with the style in force when it was made.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  FOUND_RGB, OUTLINE_RGB, PATH_EARLY_RGB, PATH_LATE_RGB, POSITION_HALO_RGB, POSITION_RGB, START_RGB,
  TARGET_FOUND_RGB, TARGET_MISSED_RGB,
  cellBox, centre, drawFoundStars, drawGridLines, drawPath, drawPosition, drawStart, drawStar, drawTargets,
  pathColour, pathRGB, rgb, timeRamp,
} from "/static/draw.js";

/**
 * @typedef {{ name: string, args: number[], strokeStyle: string, fillStyle: string, lineWidth: number }} Call
 */

/** A stand-in for CanvasRenderingContext2D that keeps every call (with the style then). */
function fakeContext() {
  /** @type {Call[]} */
  const calls = [];
  const ctx = {
    calls,
    strokeStyle: "",
    fillStyle: "",
    lineWidth: 1,
    lineCap: "butt",
    lineJoin: "miter",
  };
  for (const name of ["beginPath", "moveTo", "lineTo", "arc", "closePath", "fill", "stroke", "strokeRect", "fillRect"]) {
    ctx[name] = (...args) => calls.push({ name, args, strokeStyle: ctx.strokeStyle, fillStyle: ctx.fillStyle, lineWidth: ctx.lineWidth });
  }
  return /** @type {CanvasRenderingContext2D & { calls: Call[] }} */ (/** @type {unknown} */ (ctx));
}

/** @param {{ calls: Call[] }} ctx @param {string} name */
const only = (ctx, name) => ctx.calls.filter((c) => c.name === name);

const SIZE = { w: 32, h: 20 };

test("the four shared colours are viz.py's, and rgb() makes CSS of them", () => {
  assert.deepEqual(START_RGB, [255, 255, 255]);
  assert.deepEqual(FOUND_RGB, [0, 220, 255]);
  assert.deepEqual(TARGET_FOUND_RGB, [0, 200, 0]);
  assert.deepEqual(TARGET_MISSED_RGB, [255, 0, 0]);
  assert.equal(rgb(TARGET_FOUND_RGB), "rgb(0, 200, 0)");
  assert.equal(rgb([29, 35, 48], 0.25), "rgba(29, 35, 48, 0.25)");
});

test("the path ramp runs from viz.py's purple to its yellow, truncating as viz.py's int()", () => {
  assert.deepEqual(pathRGB(0), [68, 1, 84]);
  assert.deepEqual(pathRGB(1), [253, 231, 37]);
  assert.deepEqual(pathRGB(0), PATH_EARLY_RGB);
  assert.deepEqual(pathRGB(1), PATH_LATE_RGB);
  // _path_colour(0.5) == (int(160.5), int(116.0), int(60.5)) == (160, 116, 60)
  assert.deepEqual(pathRGB(0.5), [160, 116, 60]);
  assert.equal(pathColour(1), "rgb(253, 231, 37)");
  const ramp = timeRamp(4);
  assert.equal(ramp(0), pathColour(0));
  assert.equal(ramp(4), pathColour(1));
  assert.equal(ramp(2), pathColour(0.5));
  assert.equal(timeRamp(0)(1), pathColour(1), "a path of no steps still has a scale");
});

test("cell geometry: centres and boxes take the cell's width and height apart", () => {
  assert.deepEqual(centre([0, 0], SIZE), [16, 10]);
  assert.deepEqual(centre([2, 3], SIZE), [3.5 * 32, 2.5 * 20]);
  assert.deepEqual(cellBox([2, 3], SIZE, 2), [3 * 32 + 2, 2 * 20 + 2, 28, 16]);
  assert.deepEqual(cellBox([1, 1], { w: 24, h: 24 }, 4, 7), [28, 28, 17, 17]);
});

test("found targets are stroked in the found colour, missed ones in the missed colour", () => {
  const ctx = fakeContext();
  const targets = [[0, 0], [1, 2], [1, 2], [3, 3]]; // two share (1, 2): one press finds both
  drawTargets(ctx, targets, [[1, 2], [0, 1]], SIZE, { lineWidth: 2, inset: 2 });
  const boxes = only(ctx, "strokeRect");
  assert.equal(boxes.length, 4);
  assert.deepEqual(boxes.map((b) => b.strokeStyle), [
    rgb(TARGET_MISSED_RGB), rgb(TARGET_FOUND_RGB), rgb(TARGET_FOUND_RGB), rgb(TARGET_MISSED_RGB),
  ]);
  assert.deepEqual(boxes[1].args, cellBox([1, 2], SIZE, 2));
  assert.ok(boxes.every((b) => b.lineWidth === 2));
});

test("a path in one colour is one polyline through the centres, broken at wrap-around moves", () => {
  const ctx = fakeContext();
  drawPath(ctx, [[0, 0], [0, 1], [0, 9], [1, 9]], SIZE, { colour: "blue", lineWidth: 3 });
  assert.deepEqual(ctx.calls.map((c) => c.name), ["beginPath", "moveTo", "lineTo", "moveTo", "lineTo", "stroke"]);
  assert.deepEqual(only(ctx, "moveTo")[1].args, centre([0, 9], SIZE));
  assert.equal(only(ctx, "stroke")[0].strokeStyle, "blue");
  assert.equal(only(ctx, "stroke")[0].lineWidth, 3);
});

test("a path with a colour function strokes each segment in the colour of its step, up to `upto`", () => {
  const ctx = fakeContext();
  const positions = [[0, 0], [0, 1], [0, 1], [1, 1], [2, 1]]; // step 2 stays put (an INDICATE)
  drawPath(ctx, positions, SIZE, { colour: timeRamp(4), lineWidth: 2, upto: 3 });
  const strokes = only(ctx, "stroke");
  assert.deepEqual(strokes.map((s) => s.strokeStyle), [pathColour(1 / 4), pathColour(3 / 4)]);
  assert.deepEqual(only(ctx, "lineTo").map((c) => c.args), [centre([0, 1], SIZE), centre([1, 1], SIZE)]);

  const none = fakeContext();
  drawPath(none, positions, SIZE, { colour: timeRamp(4), lineWidth: 2, upto: 0 });
  assert.deepEqual(none.calls, [], "at step 0 there is no path yet");
});

test("the start is a white dot outlined dark; a found star is cyan and outlined dark", () => {
  const ctx = fakeContext();
  drawStart(ctx, [1, 1], SIZE);
  const [arc] = only(ctx, "arc");
  assert.deepEqual(arc.args.slice(0, 3), [...centre([1, 1], SIZE), Math.max(4, SIZE.w / 8)]);
  assert.equal(only(ctx, "fill")[0].fillStyle, rgb(START_RGB));
  assert.equal(only(ctx, "stroke")[0].strokeStyle, rgb(OUTLINE_RGB));

  const star = fakeContext();
  drawStar(star, 50, 40, 10);
  const points = only(star, "lineTo");
  assert.equal(points.length, 10, "five points and five notches");
  assert.deepEqual(points[0].args.map(Math.round), [50, 30], "the first point straight up");
  assert.equal(only(star, "fill")[0].fillStyle, rgb(FOUND_RGB));
  assert.equal(only(star, "stroke")[0].strokeStyle, rgb(OUTLINE_RGB));

  const stars = fakeContext();
  drawFoundStars(stars, [[0, 0], [2, 3]], SIZE);
  assert.equal(only(stars, "fill").length, 2);
  const top = only(stars, "lineTo")[10].args; // the second star's first point
  assert.deepEqual(top.map(Math.round), [centre([2, 3], SIZE)[0], centre([2, 3], SIZE)[1] - Math.max(6, SIZE.w / 4)]);
});

test("the position box: blue on the map, white inside dark on a picture", () => {
  const map = fakeContext();
  drawPosition(map, [1, 2], SIZE);
  const [box] = only(map, "strokeRect");
  assert.equal(box.strokeStyle, rgb(POSITION_RGB));
  assert.deepEqual(box.args, cellBox([1, 2], SIZE, 2.5, 4));

  const picture = fakeContext();
  drawPosition(picture, [1, 2], SIZE, { onPicture: true });
  assert.deepEqual(only(picture, "strokeRect").map((b) => b.strokeStyle), [rgb(POSITION_HALO_RGB), rgb(OUTLINE_RGB)]);
});

test("grid lines: every line on the map, only the inner ones over views", () => {
  const outer = fakeContext();
  drawGridLines(outer, [3, 4], SIZE, { colour: "grey", outer: true });
  assert.equal(only(outer, "moveTo").length, (3 + 1) + (4 + 1));
  assert.deepEqual(only(outer, "moveTo")[3].args, [0, 3 * SIZE.h + 0.5], "the bottom edge");

  const inner = fakeContext();
  drawGridLines(inner, [3, 4], SIZE, { colour: "grey" });
  assert.equal(only(inner, "moveTo").length, (3 - 1) + (4 - 1));
  assert.deepEqual(only(inner, "moveTo")[0].args, [0, SIZE.h + 0.5]);
  assert.equal(only(inner, "stroke")[0].strokeStyle, "grey");
});
