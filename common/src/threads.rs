//! The one reading of a thread-count setting: 0 means one worker per core.

/// The threads `requested` asks for: itself, or one per core (as the OS reports them) for 0.
pub fn resolve(requested: usize) -> usize {
    match requested {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}

/// One thread per core.
pub fn per_core() -> usize {
    resolve(0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn zero_is_one_per_core_and_any_other_count_is_itself() {
        assert!(super::resolve(0) >= 1);
        assert_eq!(super::resolve(3), 3);
        assert_eq!(super::per_core(), super::resolve(0));
    }
}
