//! Minimum-cost assignment (the Hungarian algorithm with potentials), used to give
//! each design block a detected block of its type with the least total travel.

/// For a cost matrix with `rows <= cols`, the column assigned to each row such that
/// the summed cost is minimal. O(rows^2 cols); ties go to the lower column index.
pub fn min_cost_assignment(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    if n == 0 {
        return Vec::new();
    }
    let m = cost[0].len();
    assert!(n <= m, "more rows ({n}) than columns ({m})");
    // 1-based arrays as in the classic formulation; p[j] = row matched to column j.
    let inf = f64::INFINITY;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![inf; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0usize;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![0usize; n];
    for j in 1..=m {
        if p[j] != 0 {
            out[p[j] - 1] = j - 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(c: &[Vec<f64>], a: &[usize]) -> f64 {
        a.iter().enumerate().map(|(i, &j)| c[i][j]).sum()
    }

    #[test]
    fn finds_the_optimum_against_brute_force() {
        use rand::Rng;
        let mut rng = blox_core::rng::seeded(3);
        for _ in 0..200 {
            let n = rng.random_range(1..5);
            let m = rng.random_range(n..6);
            let c: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..m).map(|_| rng.random_range(0.0..10.0)).collect())
                .collect();
            let a = min_cost_assignment(&c);
            let mut distinct = a.clone();
            distinct.sort();
            distinct.dedup();
            assert_eq!(distinct.len(), n);
            // Brute force over all injective maps.
            fn best(c: &[Vec<f64>], i: usize, used: &mut Vec<bool>) -> f64 {
                if i == c.len() {
                    return 0.0;
                }
                let mut b = f64::INFINITY;
                for j in 0..c[0].len() {
                    if !used[j] {
                        used[j] = true;
                        b = b.min(c[i][j] + best(c, i + 1, used));
                        used[j] = false;
                    }
                }
                b
            }
            let want = best(&c, 0, &mut vec![false; m]);
            assert!((total(&c, &a) - want).abs() < 1e-9);
        }
    }
}
