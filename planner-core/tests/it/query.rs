//! The service's questions against references built from plain parts: a plan from an
//! observed box is as short as the shortest BFS plan from any configuration that
//! captures the box; a plan to a region as short as the shortest BFS plan to any
//! configuration in it; every answer's margins are its steps' margins.

use super::capture::default_graph;
use planner_core::capture::PoseBox;
use planner_core::pose::{of_record, Pose};
use planner_core::query::{Destination, Origin, Planner, QueryError, Question};
use planner_core::search::plan_bfs_reference;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// BFS steps from `from` to `to`, if any.
fn bfs_steps(f: &super::capture::Fixture, from: u32, to: u32) -> Option<usize> {
    plan_bfs_reference(&f.graph, from, to).map(|p| p.len() - 1)
}

fn check_margins(planner: &Planner, answer: &planner_core::query::Answer, first: f64) {
    let index = planner.capture_index();
    assert_eq!(answer.margins.len(), answer.path.len());
    assert_eq!(answer.margins[0], first);
    for (k, w) in answer.path.windows(2).enumerate() {
        let m = index
            .margin_of_step(w[0], w[1])
            .expect("a step of the graph");
        assert_eq!(answer.margins[k + 1], m, "step {}", k + 1);
        assert!(m >= -index.tolerance(), "a step that is not an edge: {m}");
    }
    let least = answer.margins.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(answer.robustness, least);
}

#[test]
fn plans_from_observed_boxes_start_at_the_closest_capture() {
    let f = default_graph();
    let mut planner = Planner::new(&f.graph, &f.index);
    let mut rng = StdRng::seed_from_u64(14);
    let n = f.graph.num_configs() as u32;
    let mut checked = 0;
    for _ in 0..400 {
        if checked >= 40 {
            break;
        }
        let a = rng.gen_range(0..n);
        let goal = rng.gen_range(0..n);
        // Most pairs of the default graph have no plan: look at those that do.
        if bfs_steps(f, a, goal).is_none() {
            continue;
        }
        let pose = of_record(f.graph.config(a).expect("config"));
        let observed = PoseBox::new(
            Pose {
                x: pose.x + rng.gen_range(-0.05..0.05),
                ..pose
            },
            0.02,
            0.02,
            0.002,
        )
        .expect("box");
        let captures = planner.captures(&observed).expect("captures");
        let best = captures
            .iter()
            .filter_map(|c| bfs_steps(f, c.id, goal))
            .min();
        for robust in [false, true] {
            let q = Question {
                from: Origin::Observed(observed),
                to: Destination::Config(goal),
                max_steps: None,
                robust,
            };
            match (planner.plan(&q), best) {
                (Ok(answer), Some(steps)) => {
                    assert_eq!(answer.steps(), steps, "{a} -> {goal}, robust {robust}");
                    let c = captures
                        .iter()
                        .find(|c| c.id == answer.path[0])
                        .expect("the plan starts at a capture");
                    assert_eq!(*answer.path.last().expect("a goal"), goal);
                    check_margins(&planner, &answer, c.margin);
                    checked += 1;
                }
                (Err(QueryError::NoCapture), _) => assert!(captures.is_empty()),
                (Err(QueryError::Plan(_)), None) => {}
                (other, best) => panic!("{a} -> {goal}: {other:?}, BFS {best:?}"),
            }
        }
    }
    assert!(checked >= 40, "too few plans were compared: {checked}");
}

#[test]
fn robust_plans_are_as_short_and_at_least_as_robust_as_plain_ones() {
    let f = default_graph();
    let mut planner = Planner::new(&f.graph, &f.index);
    let mut rng = StdRng::seed_from_u64(15);
    let n = f.graph.num_configs() as u32;
    let mut compared = 0;
    while compared < 40 {
        let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
        let q = |robust| Question {
            from: Origin::Config(a),
            to: Destination::Config(b),
            max_steps: None,
            robust,
        };
        let (Ok(plain), Ok(robust)) = (planner.plan(&q(false)), planner.plan(&q(true))) else {
            continue;
        };
        assert_eq!(plain.steps(), robust.steps());
        assert!(robust.robustness >= plain.robustness, "{a} -> {b}");
        check_margins(&planner, &plain, f64::INFINITY);
        check_margins(&planner, &robust, f64::INFINITY);
        compared += 1;
    }
}

#[test]
fn plans_to_a_region_end_at_its_closest_member() {
    let f = default_graph();
    let mut planner = Planner::new(&f.graph, &f.index);
    let mut rng = StdRng::seed_from_u64(16);
    let n = f.graph.num_configs() as u32;
    let mut checked = 0;
    for _ in 0..40 {
        let (a, g) = (rng.gen_range(0..n), rng.gen_range(0..n));
        let region = PoseBox::new(of_record(f.graph.config(g).expect("config")), 3.0, 3.0, 0.2)
            .expect("box");
        let members = planner.capture_index().configs_in(&region);
        assert!(members.contains(&g));
        let best = members.iter().filter_map(|&m| bfs_steps(f, a, m)).min();
        let q = Question {
            from: Origin::Config(a),
            to: Destination::Region(region),
            max_steps: None,
            robust: false,
        };
        match (planner.plan(&q), best) {
            (Ok(answer), Some(steps)) => {
                assert_eq!(answer.steps(), steps);
                assert!(members.contains(answer.path.last().expect("a goal")));
                checked += 1;
            }
            (Err(QueryError::Plan(_)), None) => {}
            (other, best) => panic!("{a} -> region of {g}: {other:?}, BFS {best:?}"),
        }
    }
    assert!(checked > 5, "too few region plans were compared: {checked}");
}

#[test]
fn absurd_poses_and_empty_sets_are_refused_by_name() {
    let f = default_graph();
    let mut planner = Planner::new(&f.graph, &f.index);
    let far = Pose {
        base_face: 0,
        x: 1e100,
        y: 1e100,
        theta: 0.0,
    };
    let e = planner.nearest(&far).expect_err("off the plate");
    assert!(e.to_string().contains("off the plate"), "{e}");
    let no_face = Pose {
        base_face: 99,
        x: 10.0,
        y: 10.0,
        theta: 0.0,
    };
    assert!(matches!(
        planner.nearest(&no_face),
        Err(QueryError::OffPlate {
            what: "base face",
            ..
        })
    ));
    // A wide box on the plate: nothing holds every pose in it.
    let wide = PoseBox::new(
        Pose {
            base_face: 0,
            x: 20.0,
            y: 20.0,
            theta: 0.0,
        },
        10.0,
        10.0,
        1.0,
    )
    .expect("box");
    assert!(planner.captures(&wide).expect("on the plate").is_empty());
    let q = Question {
        from: Origin::Observed(wide),
        to: Destination::Config(0),
        max_steps: None,
        robust: false,
    };
    assert_eq!(planner.plan(&q), Err(QueryError::NoCapture));
}
