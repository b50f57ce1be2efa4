//! Can a learner tell free moves from blocked ones from the images alone? Samples random
//! free poses in a world, labels each move by ground truth, streams (image, move, label)
//! episodes into the learner as a random policy would, and reports head accuracy on
//! held-out poses. A diagnostic for the experiment, not a test.
//!
//! cargo run --release --example learnability -- [world] [model] [episodes]
use radae_nav::checked::Validate;
use radae_nav::experiment::config::Policy;
use radae_nav::experiment::models::build;
use radae_nav::experiment::probe::move_is_free;
use radae_nav::geometry::Pose2D;
use radae_nav::safety::SafetyConfig;
use radae_nav::sim::Simulator;
use radae_nav::Action;
use rand::{Rng, SeedableRng};

/// Ground truth for move `a` from the robot's pose: the experiment's own check.
fn free(sim: &Simulator, a: Action) -> bool {
    move_is_free(sim.world(), sim.pose(), a, &SafetyConfig::default())
}

fn sample(sim: &mut Simulator, rng: &mut impl Rng) -> Vec<radae_nav::preprocess::Observation> {
    let (lo, hi) = sim.world().bounds;
    loop {
        let p = Pose2D::new(
            rng.random_range(lo.x..hi.x),
            rng.random_range(lo.y..hi.y),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        if sim.set_pose(p) && sim.clearance() > 0.15 {
            return (0..5).map(|_| sim.render_observation()).collect();
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let world = args.get(1).map(|s| s.as_str()).unwrap_or("indoor");
    let model: Policy = args
        .get(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(Policy::Radae);
    let episodes: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(500);
    let mut sim = Simulator::load(world, 0, 1).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut learner: Box<dyn radae_nav::learn::Learner> = match std::env::var("LRATE") {
        Ok(v) => {
            use radae_nav::learn::config::LearnerConfig;
            let mut p = match model {
                Policy::Sdae => LearnerConfig::sdae(3),
                Policy::Lr => LearnerConfig::lr(),
                _ => LearnerConfig::radae(3),
            };
            p.learning_rate = v.parse().unwrap();
            if let Ok(b) = std::env::var("POOL") {
                p.pool_batches = b.parse().unwrap();
            }
            if let Ok(b) = std::env::var("MAXL") {
                p.max_layer = b.parse().unwrap();
            }
            Box::new(radae_nav::learn::model::Model::new(
                p.with_seed(1).validate().unwrap(),
            ))
        }
        Err(_) => build(model, 3, 1, Default::default(), &Default::default())
            .unwrap()
            .unwrap(),
    };
    let test: Vec<_> = (0..300)
        .map(|_| {
            let imgs = sample(&mut sim, &mut rng);
            let labels = Action::ALL.map(|a| free(&sim, a));
            (imgs, labels)
        })
        .collect();
    let base: Vec<f64> = (0..3)
        .map(|k| test.iter().filter(|t| t.1[k]).count() as f64 / test.len() as f64)
        .collect();
    println!("free fraction per move (L,S,R): {base:.2?}");
    let mut done = 0;
    for checkpoint in [50, 100, 200, 300, 500, 1000, 2000] {
        if checkpoint > episodes {
            break;
        }
        while done < checkpoint {
            let imgs = sample(&mut sim, &mut rng);
            let a = Action::ALL[rng.random_range(0..3)];
            let safe = free(&sim, a);
            learner.train(a, &imgs, safe);
            done += 1;
        }
        let mut acc = [0.0; 3];
        for (imgs, labels) in &test {
            let p = learner.predict(imgs);
            for k in 0..3 {
                if (p[k] > 0.5) == labels[k] {
                    acc[k] += 1.0;
                }
            }
        }
        // Rank-based AUC per head: how well p_k orders free above blocked.
        let mut auc = [0.0; 3];
        for k in 0..3 {
            let ps: Vec<(f32, bool)> = test
                .iter()
                .map(|(i, l)| (learner.predict(i)[k], l[k]))
                .collect();
            let (mut good, mut tot) = (0.0, 0.0);
            for a in ps.iter().filter(|x| x.1) {
                for b in ps.iter().filter(|x| !x.1) {
                    tot += 1.0;
                    if a.0 > b.0 {
                        good += 1.0
                    } else if a.0 == b.0 {
                        good += 0.5
                    }
                }
            }
            auc[k] = good / tot;
        }
        println!(
            "{model} after {done:5} episodes: accuracy {:.2?}  AUC {:.2?}  sizes {:?}",
            acc.map(|a| a / test.len() as f64),
            auc,
            learner.layer_sizes()
        );
    }
}
