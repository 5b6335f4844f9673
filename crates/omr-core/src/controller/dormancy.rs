//! Dormancy's rules 1-4 (control-law.md, "Dormant neurons"; documented on
//! [`Dormancy`]) applied to a controller after each accepted step: neurons fall asleep and
//! wake, and the networks' rows move with the pool's ([`super::pool`]).

use super::Controller;
use super::pool::Pool;
use crate::Real;
use crate::config::Dormancy;
use crate::network::{self, INPUTS, Marks};

/// Dormancy's rules 1-4 over the pool, moving the networks' rows with the pool's.
impl<T: Real, const K: usize> Controller<T, K> {
    /// Sum of squares of the sleeping rows' weights.
    pub(super) fn sleeping_norm2(&self) -> T {
        let mut n2 = T::zero();
        for col in &self.net.weights.data.0 {
            for &w in col.get(self.pool.awake..).unwrap_or(&[]) {
                n2 += w * w;
            }
        }
        n2
    }

    /// Exchanges rows `i` and `j` of everything kept per neuron. Rows outside `0..K`
    /// (which no caller passes) change nothing.
    fn swap_slots(&mut self, i: usize, j: usize) {
        if i == j || i >= K || j >= K {
            return;
        }
        self.net.swap_rows(i, j);
        self.prior.swap_rows(i, j);
        network::swap_rows(&mut self.leak, i, j);
        network::swap_rows(&mut self.phi, i, j);
        self.pool.swap(i, j);
    }

    /// `d^2 / (2 sigma^2)` of row `i` from the scaled input `x`; infinite (never near) for
    /// a row outside `0..K`, which no caller passes.
    fn z(&self, i: usize, x: &[T; INPUTS]) -> T {
        if i >= K {
            return T::of(f64::INFINITY);
        }
        let mut d2 = T::zero();
        for (col, &xk) in self.net.centers.data.0.iter().zip(x) {
            let d = xk - col[i];
            d2 += d * d;
        }
        d2 * self.net.inv_two_sigma2.data.0[0][i]
    }

    /// Moves sleeping row `i` to the end of the awake prefix. Nothing when all are awake
    /// or `i` is not a row (no caller does either).
    fn wake(&mut self, i: usize) {
        let a = self.pool.awake;
        if a >= K || i >= K {
            return;
        }
        self.swap_slots(i, a);
        self.pool.stamp.data.0[0][a] = self.elapsed;
        self.pool.awake += 1;
        self.pool.lower_oldest(self.elapsed);
    }

    /// Moves awake row `i` past the end of the awake prefix. Nothing when none is awake or
    /// `i` is not a row (no caller does either).
    fn sleep(&mut self, i: usize) {
        let Some(a) = self.pool.awake.checked_sub(1) else { return };
        if a >= K || i >= K {
            return;
        }
        self.pool.awake = a;
        self.swap_slots(i, a);
        self.phi.data.0[0][a] = T::zero();
        self.pool.stamp.data.0[0][a] = self.elapsed;
    }

    /// Rules 1-4 of [`Dormancy`] after an accepted step, rule 1's bookkeeping (stamps and
    /// used flags of the near rows) already done by the network pass, which found `marks`.
    /// Returns whether any neuron moved or was placed (the cached norms are then refreshed).
    pub(super) fn dormancy_step(&mut self, d: &Dormancy<T>, x: &[T; INPUTS], ns: T, marks: Marks<T>) -> bool {
        let thr = d.activation_threshold;
        let now = self.elapsed;
        let near = |p: T| p > T::zero() && p >= thr;
        let pool = &mut self.pool;
        pool.never_used = pool.never_used.saturating_sub(marks.fresh as u32);
        // The near rows were stamped `now`.
        pool.lower_oldest(now);
        // Some awake row responds above the novelty threshold (`phi >= 0` everywhere).
        let responds = pool.awake > 0 && marks.max >= d.novelty_threshold;
        let mut moved = false;
        // Rule 2, from the end so that a swap never skips a row; only when some far row
        // is due. A zero threshold means nothing is ever far, so nothing sleeps.
        if thr > T::zero() && self.pool.awake > self.pool.pinned && self.due(d) {
            if self.pool.awake == K {
                self.pool.rebuild_maps();
            }
            let mut i = self.pool.awake;
            while i > self.pool.pinned {
                i -= 1;
                let (Some(&p), Some(&stamp)) = (self.phi.as_slice().get(i), self.pool.stamp.as_slice().get(i)) else {
                    continue;
                };
                if !near(p) && now - stamp >= d.sleep_after {
                    self.sleep(i);
                    moved = true;
                }
            }
        }
        // Rule 3: the next `wake_checks` sleeping neurons in the cyclic order of their ids
        // (an order that waking and sleeping do not disturb, unlike the rows'), passing
        // over at most `K` ids.
        if self.pool.awake < K && d.wake_checks > 0 {
            let mut id = self.pool.wake_cursor as usize % K;
            let (mut tested, mut budget) = (0, K);
            while tested < d.wake_checks && budget > 0 {
                let Some((found, skipped)) = self.pool.next_asleep(id, budget) else {
                    id = (id + budget) % K;
                    break;
                };
                budget -= skipped + 1;
                tested += 1;
                let r = self.pool.rows.get(found).map_or(K, |&r| r as usize);
                if self.z(r, x) <= self.pool.cutoff {
                    self.wake(r);
                    moved = true;
                }
                id = if found + 1 == K { 0 } else { found + 1 };
            }
            self.pool.wake_cursor = id as u32;
        }
        // Rule 4.
        if d.novelty_threshold > T::zero() && !responds && ns >= d.s_floor {
            moved |= self.novelty(d, x);
        }
        if moved {
            self.pool.asleep_n2 = self.sleeping_norm2();
            self.w_norm2 = network::frobenius2(&self.net.weights);
        }
        moved
    }

    /// Whether some awake row is far and has been for `sleep_after` (`now - stamp >=
    /// sleep_after`, its stamp not refreshed this step). Nothing is looked at while even
    /// the oldest stamp an awake row can have ([`Pool::oldest`]) is younger than that;
    /// otherwise the rows are, and the bound is raised to their oldest stamp.
    fn due(&mut self, d: &Dormancy<T>) -> bool {
        let now = self.elapsed;
        let pool = &mut self.pool;
        // `now - s` only falls as `s` rises (rounding is monotone): no row is due.
        if now - pool.oldest() < d.sleep_after {
            return false;
        }
        let thr = d.activation_threshold;
        let n = pool.awake.min(K);
        let (phi, stamp) = (self.phi.as_slice(), pool.stamp.as_slice());
        let (mut due, mut oldest) = (false, now);
        for (&p, &s) in phi.iter().zip(stamp).take(n) {
            let near = p > T::zero() && p >= thr;
            due |= !near && now - s >= d.sleep_after;
            oldest = if s < oldest { s } else { oldest };
        }
        pool.set_oldest(oldest);
        due
    }

    /// Wakes the nearest sleeping neuron within reach, or places a slot at `x`.
    fn novelty(&mut self, d: &Dormancy<T>, x: &[T; INPUTS]) -> bool {
        let mut best: Option<(T, usize)> = None;
        for i in self.pool.awake..K {
            let z = self.z(i, x);
            if z <= self.pool.cutoff && best.is_none_or(|(bz, _)| z < bz) {
                best = Some((z, i));
            }
        }
        if let Some((_, i)) = best {
            self.wake(i);
            return true;
        }
        // A never-used slot first (asleep before awake), else the longest-idle sleeping one.
        let pool = &mut self.pool;
        let mut slot = None;
        if pool.never_used > 0 {
            let never = |p: &Pool<T, K>, lo: usize, hi: usize| (lo..hi).find(|&i| p.used.get(i) == Some(&false));
            slot = never(pool, pool.awake, K).or_else(|| never(pool, pool.pinned, pool.awake));
            if slot.is_none() {
                pool.never_used = 0;
            }
        }
        if slot.is_none() {
            let stamp = pool.stamp.as_slice();
            for (i, &si) in stamp.iter().enumerate().skip(pool.awake) {
                if slot.is_none_or(|j: usize| stamp.get(j).is_some_and(|&sj| si < sj)) {
                    slot = Some(i);
                }
            }
        }
        let Some(slot) = slot.filter(|&s| s < K) else {
            return false;
        };
        // Width from the distance to the nearest other center (scaled input units).
        let mut nearest = T::MAX;
        for i in (0..K).filter(|&i| i != slot) {
            let mut d2 = T::zero();
            for (k, &xk) in x.iter().enumerate() {
                let dd = xk - self.net.centers[(i, k)];
                d2 += dd * dd;
            }
            nearest = nearest.min(d2);
        }
        let sigma = if nearest < T::MAX { d.width_factor * T::sqrt_fast(nearest) } else { d.max_width };
        let sigma = sigma.max(d.min_width).min(d.max_width);
        let Ok(inv) = network::check_width(sigma) else { return false };
        for (k, &xk) in x.iter().enumerate() {
            self.net.centers[(slot, k)] = xk;
        }
        self.net.widths[slot] = sigma;
        self.net.inv_two_sigma2[slot] = inv;
        for j in 0..3 {
            self.net.weights[(slot, j)] = T::zero();
            self.leak[(slot, j)] = T::zero();
        }
        let pool = &mut self.pool;
        if !pool.used[slot] {
            pool.never_used = pool.never_used.saturating_sub(1);
        }
        pool.used[slot] = true;
        if slot >= pool.awake {
            self.wake(slot);
        } else {
            pool.stamp[slot] = self.elapsed;
            pool.lower_oldest(self.elapsed);
        }
        true
    }
}
