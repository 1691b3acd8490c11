//! The 4rooms gridworld of the paper (MiniGrid `FourRooms`, RISC's fixed layout;
//! `risc/envs/minigrid_envs.py`, `risc/envs/minigrid_rf.py`).
//!
//! 19×19 cells with outer walls, a wall row at y = 9 and a wall column at x = 9, and doors
//! at (x, y) = (9, 7), (9, 12), (6, 9) and (14, 9). The agent starts at (1, 1); the goal is
//! (17, 17). Actions 0..4 move right, down, left, up by one cell; walls block. There are
//! 260 free cells and the start→goal shortest path is 32 steps.
//!
//! The symbolic observation is an agent map and a wall map (2×19×19, 255 where set), and the
//! desired goal is a goal map (1×19×19). Because the wall map is constant, the replay
//! stores only cells ([`Cell`]) and the network input is rebuilt from them.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Grid side length.
pub const SIZE: usize = 19;

/// Cells of the grid, walls included: the length of every per-cell map ([`Cell::index`]).
pub const CELLS: usize = SIZE * SIZE;

/// One grid cell, `x` the column and `y` the row (MiniGrid's convention).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    /// Column, 0 at the left.
    pub x: u8,
    /// Row, 0 at the top.
    pub y: u8,
}

impl Cell {
    /// A cell from its column and row.
    pub const fn new(x: u8, y: u8) -> Self {
        Self { x, y }
    }

    /// Row-major index `y · 19 + x` into a 19×19 map.
    pub fn index(self) -> usize {
        usize::from(self.y) * SIZE + usize::from(self.x)
    }

    /// The cell with row-major index `i` (inverse of [`Cell::index`]).
    pub fn from_index(i: usize) -> Self {
        // Indices come from maps of SIZE×SIZE, so both fit in u8.
        Self::new((i % SIZE) as u8, (i / SIZE) as u8)
    }
}

/// A 4rooms action: 0 right, 1 down, 2 left, 3 up.
pub type Action = usize;

/// Movement of each action as (dx, dy) (MiniGrid's `DIR_TO_VEC`).
pub const ACTION_DELTAS: [(i32, i32); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

/// The fixed walls and the derived tables (free cells, distances to the goal).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FourRoomsLayout {
    walls: Vec<bool>,
    free_cells: Vec<Cell>,
    start: Cell,
    goal: Cell,
}

impl Default for FourRoomsLayout {
    fn default() -> Self {
        Self::paper()
    }
}

impl FourRoomsLayout {
    /// The layout every run of the paper uses (RISC reseeds every reset with seed 0,
    /// `risc/envs/minigrid_rf.py`; minigrid 2.1.0 then places these doors).
    pub fn paper() -> Self {
        let mut walls = vec![false; SIZE * SIZE];
        for i in 0..SIZE {
            for (x, y) in [(i, 0), (i, SIZE - 1), (0, i), (SIZE - 1, i), (9, i), (i, 9)] {
                walls[y * SIZE + x] = true;
            }
        }
        for (x, y) in [(9, 7), (9, 12), (6, 9), (14, 9)] {
            walls[y * SIZE + x] = false;
        }
        let free_cells = (0..SIZE * SIZE)
            .filter(|&i| !walls[i])
            .map(Cell::from_index)
            .collect();
        Self {
            walls,
            free_cells,
            start: Cell::new(1, 1),
            goal: Cell::new(17, 17),
        }
    }

    /// A custom 19×19 layout from text rows: `#` wall, `.` free, `A` start, `G` goal
    /// (used by tests, e.g. a corridor MDP).
    ///
    /// # Errors
    /// A message naming the row or character that is wrong.
    pub fn from_ascii(rows: &[&str]) -> Result<Self, String> {
        if rows.len() != SIZE {
            return Err(format!("expected {SIZE} rows, got {}", rows.len()));
        }
        let mut walls = vec![true; SIZE * SIZE];
        let (mut start, mut goal) = (None, None);
        for (y, row) in rows.iter().enumerate() {
            let chars: Vec<char> = row.chars().collect();
            if chars.len() != SIZE {
                return Err(format!(
                    "row {y} has {} characters, expected {SIZE}",
                    chars.len()
                ));
            }
            for (x, ch) in chars.into_iter().enumerate() {
                let c = Cell::new(x as u8, y as u8);
                match ch {
                    '#' => {}
                    '.' => walls[c.index()] = false,
                    'A' => {
                        walls[c.index()] = false;
                        start = Some(c);
                    }
                    'G' => {
                        walls[c.index()] = false;
                        goal = Some(c);
                    }
                    other => return Err(format!("row {y}: unexpected character {other:?}")),
                }
            }
        }
        let free_cells = (0..SIZE * SIZE)
            .filter(|&i| !walls[i])
            .map(Cell::from_index)
            .collect();
        Ok(Self {
            walls,
            free_cells,
            start: start.ok_or("no start cell `A`")?,
            goal: goal.ok_or("no goal cell `G`")?,
        })
    }

    /// Cells of the whole grid, walls included (the length of every per-cell map).
    pub fn cell_count(&self) -> usize {
        self.walls.len()
    }

    /// Whether `cell` is a wall.
    pub fn is_wall(&self, cell: Cell) -> bool {
        self.walls[cell.index()]
    }

    /// The wall map, row-major 19×19.
    pub fn walls(&self) -> &[bool] {
        &self.walls
    }

    /// All 260 free cells in row-major order (the order of every per-cell map we log).
    pub fn free_cells(&self) -> &[Cell] {
        &self.free_cells
    }

    /// The start cell (1, 1).
    pub fn start(&self) -> Cell {
        self.start
    }

    /// The goal cell (17, 17).
    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// The cell reached from `cell` by `action` (unchanged if a wall is in the way).
    ///
    /// # Panics
    /// If `action >= 4`.
    pub fn next_cell(&self, cell: Cell, action: Action) -> Cell {
        let (dx, dy) = ACTION_DELTAS[action];
        let nx = i32::from(cell.x) + dx;
        let ny = i32::from(cell.y) + dy;
        if nx < 0 || ny < 0 || nx >= SIZE as i32 || ny >= SIZE as i32 {
            return cell;
        }
        let next = Cell::new(nx as u8, ny as u8);
        if self.is_wall(next) { cell } else { next }
    }

    /// Shortest-path distances (in steps) from every cell to `target`, by breadth-first
    /// search; `u32::MAX` for walls. Indexed by [`Cell::index`].
    pub fn distances_to(&self, target: Cell) -> Vec<u32> {
        let mut dist = vec![u32::MAX; SIZE * SIZE];
        let mut queue = VecDeque::from([target]);
        dist[target.index()] = 0;
        while let Some(c) = queue.pop_front() {
            for a in 0..4 {
                // Moves are reversible, so distances *to* the target equal distances from it.
                let n = self.next_cell(c, a);
                if dist[n.index()] == u32::MAX {
                    dist[n.index()] = dist[c.index()] + 1;
                    queue.push_back(n);
                }
            }
        }
        dist
    }
}

/// The 4rooms environment: the layout plus the agent's position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FourRooms {
    layout: FourRoomsLayout,
    agent: Cell,
}

impl Default for FourRooms {
    fn default() -> Self {
        Self::new(FourRoomsLayout::paper())
    }
}

impl FourRooms {
    /// A new environment with the agent at the start.
    pub fn new(layout: FourRoomsLayout) -> Self {
        let agent = layout.start();
        Self { layout, agent }
    }

    /// The layout.
    pub fn layout(&self) -> &FourRoomsLayout {
        &self.layout
    }

    /// Where the agent is.
    pub fn agent(&self) -> Cell {
        self.agent
    }

    /// Puts the agent back at the start and returns the observation.
    pub fn reset(&mut self) -> Cell {
        self.agent = self.layout.start();
        self.agent
    }

    /// Puts the agent on `cell` (evaluation from every state).
    ///
    /// # Panics
    /// If `cell` is a wall.
    pub fn reset_to(&mut self, cell: Cell) -> Cell {
        assert!(
            !self.layout.is_wall(cell),
            "cannot place the agent on a wall"
        );
        self.agent = cell;
        cell
    }

    /// Moves the agent. Returns the next cell and the env reward: 1 on *entering* the goal
    /// cell, as MiniGrid pays it (cast to `bool` by the reset-free wrapper), else 0. The
    /// reset-free env never terminates or truncates by itself.
    pub fn step(&mut self, action: Action) -> (Cell, f32) {
        let next = self.layout.next_cell(self.agent, action);
        let entered_goal = next == self.layout.goal() && next != self.agent;
        self.agent = next;
        (next, if entered_goal { 1.0 } else { 0.0 })
    }

    /// `success(s', g)`: the agent map equals the goal map (as in `risc/envs/minigrid_rf.py`).
    pub fn success(next: Cell, goal: Cell) -> bool {
        next == goal
    }

    /// `reward(s', g) = float(success(s', g))`.
    pub fn reward(next: Cell, goal: Cell) -> f32 {
        if Self::success(next, goal) { 1.0 } else { 0.0 }
    }

    /// Forward goals: the task's goal states (one distinct goal map, at (17, 17)).
    pub fn goal_states(&self) -> Vec<Cell> {
        vec![self.layout.goal()]
    }

    /// Backward goals: the initial states (the agent one-hot at (1, 1)).
    pub fn initial_states(&self) -> Vec<Cell> {
        vec![self.layout.start()]
    }

    /// The symbolic observation `(2, 19, 19)` as MiniGrid renders it: channel 0 is 255 at
    /// the agent, channel 1 is 255 at walls (row y, column x).
    pub fn observation(&self, agent: Cell) -> Vec<u8> {
        let mut obs = vec![0u8; 2 * SIZE * SIZE];
        obs[agent.index()] = 255;
        for (i, &w) in self.layout.walls().iter().enumerate() {
            if w {
                obs[SIZE * SIZE + i] = 255;
            }
        }
        obs
    }

    /// The desired-goal map `(1, 19, 19)`: 255 at `goal`.
    pub fn goal_map(goal: Cell) -> Vec<u8> {
        let mut g = vec![0u8; SIZE * SIZE];
        g[goal.index()] = 255;
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_the_paper_picture() {
        let l = FourRoomsLayout::paper();
        let rows: Vec<String> = (0..SIZE)
            .map(|y| {
                (0..SIZE)
                    .map(|x| {
                        let c = Cell::new(x as u8, y as u8);
                        if c == l.start() {
                            'A'
                        } else if c == l.goal() {
                            'G'
                        } else if l.is_wall(c) {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect();
        let expected = "\
###################
#A.......#........#
#........#........#
#........#........#
#........#........#
#........#........#
#........#........#
#.................#
#........#........#
######.#######.####
#........#........#
#........#........#
#.................#
#........#........#
#........#........#
#........#........#
#........#........#
#........#.......G#
###################";
        assert_eq!(rows.join("\n"), expected);
        assert_eq!(l.free_cells().len(), 260);
    }

    #[test]
    fn shortest_path_is_32_steps() {
        let l = FourRoomsLayout::paper();
        assert_eq!(l.distances_to(l.goal())[l.start().index()], 32);
        assert_eq!(l.distances_to(l.start())[l.goal().index()], 32);
        // Every free cell is reachable.
        let d = l.distances_to(l.goal());
        assert!(l.free_cells().iter().all(|c| d[c.index()] < u32::MAX));
    }

    #[test]
    fn walls_block_and_doors_pass() {
        let mut env = FourRooms::default();
        assert_eq!(env.reset(), Cell::new(1, 1));
        assert_eq!(env.step(3).0, Cell::new(1, 1), "up into the outer wall");
        assert_eq!(env.step(2).0, Cell::new(1, 1), "left into the outer wall");
        assert_eq!(env.step(0).0, Cell::new(2, 1), "right");
        assert_eq!(env.step(1).0, Cell::new(2, 2), "down");
        env.reset_to(Cell::new(8, 1));
        assert_eq!(env.step(0).0, Cell::new(8, 1), "the x = 9 wall blocks");
        env.reset_to(Cell::new(8, 7));
        assert_eq!(env.step(0).0, Cell::new(9, 7), "door at (9, 7)");
        assert_eq!(env.step(0).0, Cell::new(10, 7));
        env.reset_to(Cell::new(6, 8));
        assert_eq!(env.step(1).0, Cell::new(6, 9), "door at (6, 9)");
        env.reset_to(Cell::new(5, 8));
        assert_eq!(env.step(1).0, Cell::new(5, 8), "the y = 9 wall blocks");
    }

    #[test]
    fn success_and_reward_are_pure_predicates_on_cells() {
        let g = Cell::new(17, 17);
        assert!(FourRooms::success(g, g));
        assert!(!FourRooms::success(Cell::new(16, 17), g));
        assert_eq!(FourRooms::reward(g, g), 1.0);
        assert_eq!(FourRooms::reward(Cell::new(1, 1), g), 0.0);
        // Relabelling with the backward goal: the start cell is a success there.
        assert!(FourRooms::success(Cell::new(1, 1), Cell::new(1, 1)));
    }

    #[test]
    fn env_reward_is_paid_on_entering_the_goal_only() {
        let mut env = FourRooms::default();
        env.reset_to(Cell::new(16, 17));
        assert_eq!(env.step(0), (Cell::new(17, 17), 1.0));
        assert_eq!(
            env.step(0),
            (Cell::new(17, 17), 0.0),
            "bumping a wall on the goal"
        );
        assert_eq!(env.step(2), (Cell::new(16, 17), 0.0));
    }

    #[test]
    fn symbolic_observation_has_agent_and_walls() {
        let env = FourRooms::default();
        let obs = env.observation(Cell::new(1, 1));
        assert_eq!(obs[SIZE + 1], 255);
        assert_eq!(
            obs.iter().take(SIZE * SIZE).filter(|&&v| v == 255).count(),
            1
        );
        let walls = obs[SIZE * SIZE..].iter().filter(|&&v| v == 255).count();
        assert_eq!(walls, SIZE * SIZE - 260);
        assert_eq!(FourRooms::goal_map(Cell::new(17, 17))[17 * SIZE + 17], 255);
    }
}
