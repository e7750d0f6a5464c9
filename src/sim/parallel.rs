//! Independent runs on every core: [`map_ordered`] applies a function to every item on as
//! many threads as the machine has cores and gives the results in the items' order, whatever
//! finishes first, so output built from them is the same as one thread's. Each run must be
//! deterministic on its own (every plant run is: same config, same inputs, same trace).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// Threads [`map_ordered`] uses for `items` items: the cores, at most one per item, at
/// least one.
pub(crate) fn workers(items: usize) -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items)
        .max(1)
}

/// `f` of every item, on [`workers`] threads taking the next item as each becomes free;
/// `done(index, &result)` is called on the calling thread as each result arrives (progress
/// lines). The result of an item whose run panicked is `None` (the panic is the worker's; the
/// other items still run).
pub(crate) fn map_ordered<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> R + Sync,
    mut done: impl FnMut(usize, &R),
) -> Vec<Option<R>> {
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, R)>();
    std::thread::scope(|sc| {
        let handles: Vec<_> = (0..workers(items.len()))
            .map(|_| {
                let tx = tx.clone();
                let (next, f) = (&next, &f);
                sc.spawn(move || loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    if tx.send((i, f(item))).is_err() {
                        break;
                    }
                })
            })
            .collect();
        drop(tx);
        for (i, r) in rx {
            done(i, &r);
            out[i] = Some(r);
        }
        // Joined here, so a worker's panic is this item's `None`, not the scope's panic.
        for h in handles {
            let _ = h.join();
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_the_items_order_and_a_panicking_item_is_none() {
        let items: Vec<u64> = (0..50).collect();
        let mut seen = Vec::new();
        let r = map_ordered(
            &items,
            |&x| {
                // Uneven work, so that items finish out of order.
                let mut acc = 0u64;
                for k in 0..(50 - x) * 20_000 {
                    acc = acc.wrapping_add(k ^ x);
                }
                std::hint::black_box(acc);
                assert!(x != 17, "item 17 fails");
                x * x
            },
            |i, _| seen.push(i),
        );
        assert_eq!(r.len(), 50);
        for (i, x) in r.iter().enumerate() {
            if i == 17 {
                assert!(x.is_none());
            } else {
                assert_eq!(*x, Some(i as u64 * i as u64));
            }
        }
        seen.sort_unstable();
        let want: Vec<usize> = (0..50).filter(|&i| i != 17).collect();
        assert_eq!(seen, want, "done is told of every finished item once");
    }
}
