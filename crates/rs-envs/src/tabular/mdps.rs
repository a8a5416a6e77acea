//! The MDPs of the truth preset and their relatives, by their tables: the gambles, the risky
//! shortcut, the cliff edge (all layered: each state occurs at one step only, so every episode
//! ends before the cap) and the slippery cliff (where the cap binds).

use super::{Outcome, TabularMdp};

impl TabularMdp {
    /// **Gamble.** One decision, then the episode ends: action 0 pays `sure` for certain,
    /// action 1 (the lottery) pays `win` with probability `p` and `lose` otherwise.
    ///
    /// With `win = sure + d` and `lose = sure − d` (d = win − sure > 0), p·e^{βd} + (1 − p)·e^{−βd}
    /// = 1 at the switch, whose root other than β = 0 is the closed form
    /// β* = ln((1 − p)/p) / (win − sure); shifting every reward by a constant (the costs
    /// version) shifts both certainty equivalents alike and leaves β* where it is.
    pub fn gamble(sure: f64, win: f64, lose: f64, p: f64) -> Self {
        let t = vec![
            vec![
                vec![Outcome {
                    prob: 1.0,
                    next: 1,
                    reward: sure,
                }],
                vec![
                    Outcome {
                        prob: p,
                        next: 1,
                        reward: win,
                    },
                    Outcome {
                        prob: 1.0 - p,
                        next: 1,
                        reward: lose,
                    },
                ],
            ],
            vec![],
        ];
        let mut mdp = TabularMdp::new("gamble", t, vec![false, true], 0, 1)
            .expect("a valid gamble for 0 < p < 1");
        mdp.risky_action = 1;
        mdp.action_names = vec!["sure".into(), "lottery".into()];
        mdp.state_names = vec!["start".into(), "end".into()];
        mdp
    }

    /// The paper-sized gamble: a sure 1, or 2 with probability 0.6 and 0 otherwise (mean 1.2).
    /// The risk-neutral choice is the lottery; below β* = ln(0.4/0.6) ≈ −0.405 the sure 1.
    pub fn gamble_default() -> Self {
        Self::gamble(1.0, 2.0, 0.0, 0.6)
    }

    /// The costs version of [`TabularMdp::gamble_default`], every reward less 2 (as Acrobot's
    /// rewards are costs): a sure −1, or 0 with probability 0.6 and −2 otherwise. The switching
    /// β is the same (the certainty equivalent shifts by the constant).
    pub fn gamble_costs() -> Self {
        let mut m = Self::gamble(-1.0, 0.0, -2.0, 0.6);
        m.name = "gamble-costs".into();
        m
    }

    /// **Risky shortcut.** From the start (state 0), action 0 takes the short path of `short`
    /// steps, each of which crashes with probability `q` (terminal, reward `−crash`) and
    /// otherwise moves on at −1; action 1 takes the safe path of `long` steps at −1 each. Both
    /// paths end in the goal (terminal). Along a path both actions do the same.
    ///
    /// States: 0 start, 1..short the short path's, then the long path's, then the goal and the
    /// crash.
    pub fn risky_shortcut(short: usize, long: usize, q: f64, crash: f64) -> Self {
        let n = 1 + (short - 1) + (long - 1) + 2;
        let goal = n - 2;
        let wreck = n - 1;
        let mut t = vec![Vec::new(); n];
        let mut terminal = vec![false; n];
        terminal[goal] = true;
        terminal[wreck] = true;
        let on_short = |k: usize| if k == short { goal } else { k }; // short-path state k (1-based)
        let on_long = |k: usize| if k == long { goal } else { short - 1 + k };
        let risky = |next: usize| {
            vec![
                Outcome {
                    prob: 1.0 - q,
                    next,
                    reward: -1.0,
                },
                Outcome {
                    prob: q,
                    next: wreck,
                    reward: -crash,
                },
            ]
        };
        let safe = |next: usize| {
            vec![Outcome {
                prob: 1.0,
                next,
                reward: -1.0,
            }]
        };
        t[0] = vec![risky(on_short(1)), safe(on_long(1))];
        for (k, slot) in t.iter_mut().enumerate().take(short).skip(1) {
            let row = risky(on_short(k + 1));
            *slot = vec![row.clone(), row];
        }
        for k in 1..long {
            let row = safe(on_long(k + 1));
            t[short - 1 + k] = vec![row.clone(), row];
        }
        let mut mdp = TabularMdp::new("risky-shortcut", t, terminal, 0, 100)
            .expect("a valid shortcut for short, long >= 1 and 0 < q < 1");
        mdp.risky_action = 0;
        mdp.action_names = vec!["short".into(), "safe".into()];
        mdp.state_names = std::iter::once("start".to_string())
            .chain((1..short).map(|k| format!("short {k}")))
            .chain((1..long).map(|k| format!("safe {k}")))
            .chain(["goal".to_string(), "crash".to_string()])
            .collect();
        mdp
    }

    /// The default shortcut: 3 steps with a crash probability of 0.05 each (reward −20)
    /// against 8 safe steps; γ = 0.99 in its tests.
    pub fn risky_shortcut_default() -> Self {
        Self::risky_shortcut(3, 8, 0.05, 20.0)
    }

    /// **Slippery cliff.** A grid of `rows` × `cols` (row 0 at the top) with the start at the
    /// bottom left, the goal at the bottom right and the cliff between them on the bottom row.
    /// Actions 0 up, 1 right, 2 down, 3 left; each step costs −1, and with probability `slip`
    /// the move goes in one of the two perpendicular directions instead (half each). Moving
    /// off the grid stays in place; entering the cliff ends the episode with reward −`fall`;
    /// entering the goal ends it.
    ///
    /// The route along the cliff is shortest. [`TabularMdp::risky_action`] is "right" (along the
    /// cliff edge) and [`TabularMdp::decision_state`] the state above the start. What the
    /// default cliff's optimum does as β decreases is not a safer route (see
    /// [`TabularMdp::slippery_cliff_default`]), and a wandering policy can reach the cap, so it
    /// is not in the truth preset: [`TabularMdp::cliff_edge`] is.
    pub fn slippery_cliff(rows: usize, cols: usize, slip: f64, fall: f64) -> Self {
        let n = rows * cols;
        let id = |r: usize, c: usize| r * cols + c;
        let start = id(rows - 1, 0);
        let goal = id(rows - 1, cols - 1);
        let is_cliff = |r: usize, c: usize| r == rows - 1 && c > 0 && c < cols - 1;
        let mut terminal = vec![false; n];
        terminal[goal] = true;
        for c in 1..cols - 1 {
            terminal[id(rows - 1, c)] = true;
        }
        let moves: [(isize, isize); 4] = [(-1, 0), (0, 1), (1, 0), (0, -1)];
        let mut t = vec![Vec::new(); n];
        for r in 0..rows {
            for c in 0..cols {
                let s = id(r, c);
                if terminal[s] {
                    continue;
                }
                t[s] = (0..4)
                    .map(|a| {
                        let dirs = [
                            (a, 1.0 - slip),
                            ((a + 1) % 4, slip / 2.0),
                            ((a + 3) % 4, slip / 2.0),
                        ];
                        let mut outs: Vec<Outcome> = Vec::new();
                        for (d, prob) in dirs {
                            if prob <= 0.0 {
                                continue;
                            }
                            let (dr, dc) = moves[d];
                            let (nr, nc) = (r as isize + dr, c as isize + dc);
                            let (nr, nc) =
                                if nr < 0 || nc < 0 || nr >= rows as isize || nc >= cols as isize {
                                    (r, c)
                                } else {
                                    (nr as usize, nc as usize)
                                };
                            let next = id(nr, nc);
                            let reward = if is_cliff(nr, nc) { -fall } else { -1.0 };
                            match outs.iter_mut().find(|o| o.next == next) {
                                Some(o) => o.prob += prob,
                                None => outs.push(Outcome { prob, next, reward }),
                            }
                        }
                        outs
                    })
                    .collect();
            }
        }
        let mut mdp = TabularMdp::new("slippery-cliff", t, terminal, start, 100)
            .expect("a valid cliff for rows >= 2, cols >= 3 and 0 <= slip < 1");
        mdp.risky_action = 1;
        mdp.action_names = vec!["up".into(), "right".into(), "down".into(), "left".into()];
        mdp.decision_state = id(rows - 2, 0);
        mdp.state_names = (0..n)
            .map(|s| format!("({}, {})", s / cols, s % cols))
            .collect();
        mdp
    }

    /// The default cliff: 3 × 5, slip 0.1, a fall costs −10. With γ = 0.99 the risk-neutral
    /// route runs along the edge. Under the nested recursion the decision state (above the
    /// start) switches once in β ∈ [−2, 1], at β* ≈ −1.05, from "right" to "down": back to the
    /// start, to jump into the cliff (a sure −10 ends the episode). The start state itself
    /// switches from "up" to jumping at β ≈ −0.5487. The route along the top row is never
    /// optimal in that range (the tests assert each of these).
    pub fn slippery_cliff_default() -> Self {
        Self::slippery_cliff(3, 5, 0.1, 10.0)
    }

    /// **Cliff edge.** A walk of `columns` steps along a cliff, on two rows: row 0 is the edge
    /// (the cliff lies beside it), row 1 the ground one step away from it. Every step moves one
    /// column on. On the edge the action is 0 `along` (stay on the edge: −1, but the edge is
    /// slippery and with probability `slip` the walker falls into the cliff, reward −`fall`,
    /// the episode ends) or 1 `away` (step away from the edge onto row 1, −1 − `detour`, never
    /// falling). Row 1 is the safe path: both actions walk on along it at −1 and it never
    /// leads back to the edge; no action jumps. The episode ends after the last column (the
    /// goal, from either row) or in the cliff.
    ///
    /// - **Action space**: `Discrete(2)`.
    /// - **Observation**: the state, `row · columns + column` (then the goal, then the cliff).
    /// - **Reward**: −1 a step, −1 − `detour` for the step away, −`fall` for a fall.
    /// - **Start**: the edge's first column; [`TabularMdp::decision_state`] is the start.
    /// - **End**: terminated at the goal or in the cliff, always within `columns` steps (the
    ///   MDP is layered: [`TabularMdp::layers`]; the cap of 100 never binds).
    ///
    /// The risky route walks the edge ([`TabularMdp::risky_action`] is `along`); the safe one
    /// steps away at once and walks row 1, a sure −`columns` − `detour`; in between, a walker
    /// may step away at any column.
    pub fn cliff_edge(columns: usize, slip: f64, fall: f64, detour: f64) -> Self {
        let id = |row: usize, col: usize| row * columns + col;
        let (goal, cliff) = (2 * columns, 2 * columns + 1);
        let mut t = vec![Vec::new(); 2 * columns + 2];
        for row in 0..2 {
            for col in 0..columns {
                let cell = |r: usize| {
                    if col + 1 == columns {
                        goal
                    } else {
                        id(r, col + 1)
                    }
                };
                let sure = |next: usize, reward: f64| {
                    vec![Outcome {
                        prob: 1.0,
                        next,
                        reward,
                    }]
                };
                t[id(row, col)] = if row == 0 {
                    let along = vec![
                        Outcome {
                            prob: 1.0 - slip,
                            next: cell(0),
                            reward: -1.0,
                        },
                        Outcome {
                            prob: slip,
                            next: cliff,
                            reward: -fall,
                        },
                    ];
                    vec![along, sure(cell(1), -1.0 - detour)]
                } else {
                    vec![sure(cell(1), -1.0); 2]
                };
            }
        }
        let mut terminal = vec![false; 2 * columns + 2];
        terminal[goal] = true;
        terminal[cliff] = true;
        let mut mdp = TabularMdp::new("cliff-edge", t, terminal, id(0, 0), 100)
            .expect("a valid cliff edge for columns >= 1 and 0 < slip < 1");
        mdp.risky_action = 0;
        mdp.action_names = vec!["along".into(), "away".into()];
        mdp.state_names = (0..2)
            .flat_map(|row| {
                let side = if row == 0 { "edge" } else { "row 1" };
                (0..columns).map(move |col| format!("{side}, column {col}"))
            })
            .chain(["goal".to_string(), "cliff".to_string()])
            .collect();
        mdp
    }

    /// The preset's cliff edge: 5 columns, slip 0.05, a fall costs −10, a detour −3 more. At
    /// β = 0 (γ = 0.99) the edge route is optimal (certainty equivalent −6.44 against the safe
    /// route's −7.90); every edge state switches once, to `away` below its own β (under
    /// the nested recursion the start at β* ≈ −0.2556, the last column at ≈ −0.4526; the tests
    /// and docs/learners.md list each, for each objective), and row 1 never switches.
    pub fn cliff_edge_default() -> Self {
        Self::cliff_edge(5, 0.05, 10.0, 3.0)
    }
}
