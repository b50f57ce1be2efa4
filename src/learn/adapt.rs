//! The structural operations of RA-DAE (section 4, eq. 2; docs/ALGORITHM.md section 4) on
//! a [`Network`] whose layers really change size: Increment(Delta) and Merge(Delta). The
//! data-driven parts (training the new neurons on B_r, fine-tuning, Pool on B_ft) live in
//! the model ([`crate::learn::model`]), which owns the pools.
//!
//! Consistency kept by both operations when layer l changes size: the rows of W_l and
//! b_l, the columns of the next layer's W_{l+1} (or of the heads, on the top layer), and
//! the next layer's decoder bias b'_{l+1} (it reconstructs h_l, one entry per neuron).

use super::math::{gemm, View};
use super::network::{init_weights, Network};
use nalgebra::DMatrix;
use rand::Rng;

impl Network {
    /// Increment(Delta) (section 4): appends `delta` neurons to hidden layer `l`
    /// (0-based). Their incoming weights are drawn like the initial ones and their biases
    /// are 0; their **outgoing** weights (next layer's columns, or the heads' columns on
    /// the top layer) start at 0, so every head output and every existing activation is
    /// unchanged at insertion. (The tied decoder's reconstruction does change: a new
    /// neuron's incoming weights are also its decoder weights.) Returns the index of the
    /// first new neuron.
    ///
    /// ```
    /// use radae_nav::learn::network::Network;
    /// use rand::SeedableRng;
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let mut net = Network::new(20, &[6, 4], &mut rng);
    /// assert_eq!(net.increment(0, 5, &mut rng), 6);
    /// assert_eq!(net.sizes(), vec![11, 4]);
    /// ```
    pub fn increment(&mut self, l: usize, delta: usize, rng: &mut impl Rng) -> usize {
        let j = self.layers().len();
        assert!(l < j, "Increment: no hidden layer {l}");
        let old = self.layers()[l].size();
        let inputs = self.layers()[l].inputs();
        let new_rows = init_weights(delta, inputs, inputs + old + delta, rng);
        {
            let layer = &mut self.layers_mut()[l];
            let w = std::mem::replace(&mut layer.w, DMatrix::zeros(0, 0));
            let mut w = w.insert_rows(old, delta, 0.0);
            w.rows_mut(old, delta).copy_from(&new_rows);
            layer.w = w;
            let b = std::mem::replace(&mut layer.b, nalgebra::DVector::zeros(0));
            layer.b = b.insert_rows(old, delta, 0.0);
        }
        if l + 1 < j {
            let next = &mut self.layers_mut()[l + 1];
            let w = std::mem::replace(&mut next.w, DMatrix::zeros(0, 0));
            next.w = w.insert_columns(old, delta, 0.0);
            let bp = std::mem::replace(&mut next.b_prime, nalgebra::DVector::zeros(0));
            next.b_prime = bp.insert_rows(old, delta, 0.0);
        } else {
            let heads = self.heads_mut();
            let v = std::mem::replace(&mut heads.v, DMatrix::zeros(0, 0));
            heads.v = v.insert_columns(old, delta, 0.0);
        }
        old
    }

    /// Merge(Delta) (section 4): replaces the `delta` most similar pairs of neurons of
    /// layer `l` (cosine similarity of their incoming weight vectors, see
    /// [`most_similar_pairs`]) by one neuron each: incoming weights and bias averaged,
    /// outgoing weights summed (the next layer then sees h_i + h_j ~ 2 h, which is what it
    /// saw from the pair), the next decoder bias averaged. Merging two identical neurons
    /// leaves every head output unchanged. Returns the merged pairs (kept, removed).
    ///
    /// ```
    /// use radae_nav::learn::network::Network;
    /// use rand::SeedableRng;
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let mut net = Network::new(20, &[12], &mut rng);
    /// assert_eq!(net.merge(0, 5).len(), 5);
    /// assert_eq!(net.sizes(), vec![7]);
    /// ```
    pub fn merge(&mut self, l: usize, delta: usize) -> Vec<(usize, usize)> {
        self.merge_similar(l, delta, f32::NEG_INFINITY)
    }

    /// Merge(Delta) restricted to pairs whose cosine similarity is at least
    /// `min_similarity` (authors: 0.94): neurons that still encode different features are
    /// never averaged, so Merge removes redundancy rather than capacity. Fewer than `delta`
    /// pairs (or none) may qualify.
    pub fn merge_similar(
        &mut self,
        l: usize,
        delta: usize,
        min_similarity: f32,
    ) -> Vec<(usize, usize)> {
        let j = self.layers().len();
        assert!(l < j, "Merge: no hidden layer {l}");
        let pairs: Vec<(usize, usize)> =
            most_similar_pairs_scored(&self.layers()[l].w, delta, min_similarity)
                .into_iter()
                .map(|(_, a, b)| (a, b))
                .collect();
        if pairs.is_empty() {
            return pairs;
        }
        {
            let layer = &mut self.layers_mut()[l];
            for &(a, b) in &pairs {
                let avg = (layer.w.row(a) + layer.w.row(b)) * 0.5;
                layer.w.row_mut(a).copy_from(&avg);
                layer.b[a] = 0.5 * (layer.b[a] + layer.b[b]);
            }
        }
        let mut removed: Vec<usize> = pairs.iter().map(|p| p.1).collect();
        removed.sort_unstable();
        {
            let layer = &mut self.layers_mut()[l];
            let w = std::mem::replace(&mut layer.w, DMatrix::zeros(0, 0));
            layer.w = w.remove_rows_at(&removed);
            let b = std::mem::replace(&mut layer.b, nalgebra::DVector::zeros(0));
            layer.b = b.remove_rows_at(&removed);
        }
        let out = if l + 1 < j {
            let next = &mut self.layers_mut()[l + 1];
            for &(a, b) in &pairs {
                let sum = next.w.column(a) + next.w.column(b);
                next.w.column_mut(a).copy_from(&sum);
                next.b_prime[a] = 0.5 * (next.b_prime[a] + next.b_prime[b]);
            }
            let bp = std::mem::replace(&mut next.b_prime, nalgebra::DVector::zeros(0));
            next.b_prime = bp.remove_rows_at(&removed);
            &mut next.w
        } else {
            let heads = self.heads_mut();
            for &(a, b) in &pairs {
                let sum = heads.v.column(a) + heads.v.column(b);
                heads.v.column_mut(a).copy_from(&sum);
            }
            &mut heads.v
        };
        let w = std::mem::replace(out, DMatrix::zeros(0, 0));
        *out = w.remove_columns_at(&removed);
        pairs
    }
}

/// The `delta` most similar disjoint pairs of rows of `w` by cosine similarity, most
/// similar first: all pairs are ranked, then taken greedily, skipping a pair that reuses
/// a neuron. Each pair is `(i, j)` with `i < j`. Cost: one Gram matrix W W^T.
pub fn most_similar_pairs(w: &DMatrix<f32>, delta: usize) -> Vec<(usize, usize)> {
    most_similar_pairs_scored(w, delta, f32::NEG_INFINITY)
        .into_iter()
        .map(|(_, i, j)| (i, j))
        .collect()
}

/// [`most_similar_pairs`] with each pair's cosine similarity, keeping only pairs at or
/// above `min_similarity`.
pub fn most_similar_pairs_scored(
    w: &DMatrix<f32>,
    delta: usize,
    min_similarity: f32,
) -> Vec<(f32, usize, usize)> {
    let h = w.nrows();
    let mut gram = DMatrix::zeros(h, h);
    gemm(1.0, View::of(w), View::of(w).t(), 0.0, &mut gram);
    let norms: Vec<f32> = (0..h)
        .map(|i| gram[(i, i)].max(0.0).sqrt().max(1e-12))
        .collect();
    let mut cand: Vec<(f32, usize, usize)> = Vec::with_capacity(h * h.saturating_sub(1) / 2);
    for j in 0..h {
        for i in 0..j {
            cand.push((gram[(i, j)] / (norms[i] * norms[j]), i, j));
        }
    }
    // Most similar first; ties by index so the choice is deterministic.
    cand.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; h];
    let mut out = Vec::with_capacity(delta);
    for (c, i, j) in cand {
        if out.len() == delta || c < min_similarity {
            break;
        }
        if !used[i] && !used[j] {
            used[i] = true;
            used[j] = true;
            out.push((c, i, j));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn probe(d: usize, n: usize, rng: &mut ChaCha8Rng) -> DMatrix<f32> {
        DMatrix::from_fn(d, n, |_, _| rng.random_range(-0.5..0.5f32))
    }

    /// Gives the heads non-zero weights so the outputs depend on every top neuron.
    fn random_heads(net: &mut Network, rng: &mut ChaCha8Rng) {
        let h = net.heads_mut();
        h.v = DMatrix::from_fn(h.v.nrows(), h.v.ncols(), |_, _| rng.random_range(-1.0..1.0));
    }

    #[test]
    fn merge_similar_takes_only_pairs_above_the_threshold() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut net = Network::new(200, &[12], &mut rng);
        // Neuron 7 becomes a near copy of neuron 3 (cosine ~ 0.9999).
        {
            let w = &mut net.layers_mut()[0].w;
            let row = w.row(3).clone_owned() * 1.01;
            w.row_mut(7).copy_from(&row);
            w[(7, 0)] += 1e-3;
        }
        let scored = most_similar_pairs_scored(&net.layers()[0].w, 5, 0.94);
        assert_eq!(scored.len(), 1, "{scored:?}");
        assert_eq!((scored[0].1, scored[0].2), (3, 7));
        assert!(scored[0].0 > 0.999);
        assert_eq!(net.merge_similar(0, 5, 0.94), vec![(3, 7)]);
        assert_eq!(net.sizes(), vec![11]);
        // Without a threshold, Delta pairs go whatever their similarity.
        assert_eq!(net.merge_similar(0, 5, -1.0).len(), 5);
        assert_eq!(net.sizes(), vec![6]);
    }

    #[test]
    fn increment_grows_and_keeps_outputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for l in 0..3 {
            let mut net = Network::new(30, &[8, 6, 4], &mut rng);
            random_heads(&mut net, &mut rng);
            let x = probe(30, 7, &mut rng);
            let before = net.head_outputs(&x);
            let acts_before = net.activations(&x);
            let first = net.increment(l, 5, &mut rng);
            let mut want = vec![8, 6, 4];
            want[l] += 5;
            assert_eq!(net.sizes(), want);
            assert_eq!(first, [8, 6, 4][l]);
            // Shapes chain: the network can be rebuilt from its parts.
            assert!(Network::from_parts(30, net.layers().to_vec(), net.heads().clone()).is_some());
            let after = net.head_outputs(&x);
            assert!((before - after).abs().max() < 1e-6, "layer {l}");
            // Existing neurons of every layer keep their activations.
            let acts_after = net.activations(&x);
            for (i, (a, b)) in acts_before.iter().zip(&acts_after).enumerate() {
                let r = a.nrows();
                assert!((a - b.rows(0, r)).abs().max() < 1e-6, "layer {l}, acts {i}");
            }
        }
    }

    #[test]
    fn merging_duplicates_keeps_outputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for l in 0..2 {
            let mut net = Network::new(25, &[10, 7], &mut rng);
            random_heads(&mut net, &mut rng);
            // Make neurons (1, 6) and (2, 4) of layer l exact duplicates.
            {
                let layer = &mut net.layers_mut()[l];
                for (a, b) in [(1usize, 6usize), (2, 4)] {
                    let row = layer.w.row(a).into_owned();
                    layer.w.row_mut(b).copy_from(&row);
                    layer.b[b] = layer.b[a];
                }
            }
            let x = probe(25, 6, &mut rng);
            let before = net.head_outputs(&x);
            let mut pairs = net.merge(l, 2);
            pairs.sort_unstable();
            assert_eq!(
                pairs,
                vec![(1, 6), (2, 4)],
                "the duplicates are the most similar"
            );
            let mut want = vec![10, 7];
            want[l] -= 2;
            assert_eq!(net.sizes(), want);
            assert!(Network::from_parts(25, net.layers().to_vec(), net.heads().clone()).is_some());
            let after = net.head_outputs(&x);
            assert!((before - after).abs().max() < 1e-6, "layer {l}");
        }
    }

    #[test]
    fn most_similar_pairs_ranks_by_cosine_and_is_disjoint() {
        // Rows: 0 and 3 nearly parallel (cos ~ 1, different norms), 1 and 2 at 45 degrees,
        // 4 orthogonal to everything else.
        let w = DMatrix::from_row_slice(
            5,
            3,
            &[
                1.0, 0.0, 0.0, //
                0.0, 1.0, 0.0, //
                0.0, 1.0, 1.0, //
                3.0, 0.01, 0.0, //
                0.0, 0.0, -1.0,
            ],
        );
        assert_eq!(most_similar_pairs(&w, 1), vec![(0, 3)]);
        let two = most_similar_pairs(&w, 2);
        assert_eq!(two, vec![(0, 3), (1, 2)]);
        // No neuron is used twice, even when asked for more than H / 2 pairs.
        let all = most_similar_pairs(&w, 5);
        assert_eq!(all.len(), 2);
    }

    #[test]
    fn merge_averages_incoming_and_sums_outgoing() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut net = Network::new(4, &[3, 2], &mut rng);
        {
            let l0 = &mut net.layers_mut()[0];
            l0.w = DMatrix::from_row_slice(
                3,
                4,
                &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.9, 0.1, 0.0, 0.0],
            );
            l0.b = nalgebra::DVector::from_vec(vec![0.2, 0.0, 0.4]);
        }
        let next_before = net.layers()[1].w.clone();
        assert_eq!(net.merge(0, 1), vec![(0, 2)]);
        let l0 = &net.layers()[0];
        assert!((l0.w[(0, 0)] - 0.95).abs() < 1e-6 && (l0.w[(0, 1)] - 0.05).abs() < 1e-6);
        assert!((l0.b[0] - 0.3).abs() < 1e-6);
        let next = &net.layers()[1].w;
        for r in 0..2 {
            assert!((next[(r, 0)] - (next_before[(r, 0)] + next_before[(r, 2)])).abs() < 1e-6);
            assert_eq!(next[(r, 1)], next_before[(r, 1)]);
        }
    }
}
