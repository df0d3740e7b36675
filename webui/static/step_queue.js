// @ts-check
// Key presses become steps: queued in order, sent one at a time, each with its own seq.
//
// Fast typing never loses a press (they wait in the queue) and never double-steps: a
// press keeps its seq across retries, and the server answers a repeated seq with the
// answer it gave the first time.

import { ApiError, backoffMs, sleep } from "/static/common.js";

/**
 * One key press on its way to the server.
 * @typedef {object} StepItem
 * @property {number} seq
 * @property {string} action
 * @property {number} client_ts
 */

/**
 * @typedef {object} StepQueueOptions
 * @property {number} firstSeq
 * @property {(item: StepItem) => Promise<any>} send
 * @property {() => Promise<number | null>} resync
 * @property {(answer: any, item: StepItem) => void} onAnswer
 * @property {(text: string, offline: boolean) => void} [onStatus]
 * @property {(item: StepItem) => void} [onDiscard]
 * @property {(err: ApiError) => void} [onFatal] a 4xx other than 409: the queue stops
 */

export class StepQueue {
  /**
   * send(item) -> Promise<answer>: one POST of {seq, action, client_ts}.
   * resync() -> Promise<nextSeq|null>: asks the server where the episode stands after a
   *   409; null means the episode is over and the queue should stop.
   * onAnswer(answer, item): called in seq order, once per step the server took.
   * onStatus(text, offline): progress of retries for the participant.
   * onDiscard(item): a press that came after the episode ended.
   * onFatal(err): the server refused a step (a 4xx other than 409); the queue stops.
   * @param {StepQueueOptions} options
   */
  constructor({ firstSeq, send, resync, onAnswer, onStatus = () => {}, onDiscard = () => {}, onFatal = () => {} }) {
    this.nextSeq = firstSeq;
    /** @type {StepItem[]} */
    this.items = [];
    this.send = send;
    this.resync = resync;
    this.onAnswer = onAnswer;
    this.onStatus = onStatus;
    this.onDiscard = onDiscard;
    this.onFatal = onFatal;
    this.busy = false;
    this.stopped = false;
  }

  get pending() {
    return this.items.length;
  }

  /** @param {string} action */
  push(action) {
    const item = { seq: this.nextSeq++, action, client_ts: Date.now() };
    if (this.stopped) {
      this.onDiscard(item);
      return;
    }
    this.items.push(item);
    this.pump();
  }

  /** No more steps: the episode ended. Whatever is still queued is discarded. */
  stop() {
    this.stopped = true;
    for (const item of this.items.splice(0)) this.onDiscard(item);
  }

  async pump() {
    if (this.busy) return;
    this.busy = true;
    let failures = 0;
    while (this.items.length && !this.stopped) {
      const item = this.items[0];
      let answer;
      try {
        answer = await this.send(item);
      } catch (err) {
        if (err instanceof ApiError && err.status === 409) {
          if (!(await this.renumber())) break;
          continue;
        }
        if (err instanceof ApiError && err.status >= 400 && err.status < 500) {
          this.onFatal(err);
          this.stop();
          break;
        }
        // network error or a 5xx: try the same seq again, a little later each time
        const wait = backoffMs(failures);
        failures += 1;
        this.onStatus(`Connection problem, retrying… (${failures})`, true);
        await sleep(wait);
        continue;
      }
      if (failures) this.onStatus("", false);
      failures = 0;
      this.items.shift();
      this.onAnswer(answer, item);
      if (answer.done || answer.terminated || answer.truncated) this.stop();
    }
    this.busy = false;
  }

  /** After a 409 the server and the page disagree on the seq: take the server's count. */
  async renumber() {
    let next;
    for (let attempt = 0; ; attempt++) {
      try {
        next = await this.resync();
        break;
      } catch (err) {
        if (err instanceof ApiError && err.status < 500) {
          this.onFatal(err);
          this.stop();
          return false;
        }
        await sleep(backoffMs(attempt));
      }
    }
    if (next === null) {
      this.stop();
      return false;
    }
    this.nextSeq = next;
    for (const item of this.items) item.seq = this.nextSeq++;
    return true;
  }
}
