//! Cells, colours and MiniGrid's integer encoding of them.
//!
//! MiniGrid encodes a cell as an `(object, colour, state)` triple of small integers
//! (`minigrid/core/constants.py`). KeyCorridor uses only a few of them: unseen 0, empty 1,
//! wall 2, door 4, key 5, goal 8 (our exit); colours red 0, green 1, blue 2, purple 3,
//! yellow 4, grey 5; door states open 0, closed 1, locked 2. Walls are grey, the goal green,
//! and only doors carry a non-zero state — so at most 28 triples can occur, and each one gets
//! a 5-bit code ([`triple_code`] / [`code_triple`]) used to pack a 5×5 view into a `u128`.

/// MiniGrid's object id of a cell never seen (outside the view or occluded).
pub const OBJECT_UNSEEN: u8 = 0;
/// MiniGrid's object id of an empty cell.
pub const OBJECT_EMPTY: u8 = 1;
/// MiniGrid's object id of a wall.
pub const OBJECT_WALL: u8 = 2;
/// MiniGrid's object id of a door.
pub const OBJECT_DOOR: u8 = 4;
/// MiniGrid's object id of a key.
pub const OBJECT_KEY: u8 = 5;
/// MiniGrid's object id of a ball (MiniGrid's KeyCorridor goal object; not used by our variant).
pub const OBJECT_BALL: u8 = 6;
/// MiniGrid's object id of a goal cell: the dissertation's exit.
pub const OBJECT_GOAL: u8 = 8;

/// MiniGrid's door state "open".
pub const DOOR_OPEN: u8 = 0;
/// MiniGrid's door state "closed" (and unlocked).
pub const DOOR_CLOSED: u8 = 1;
/// MiniGrid's door state "locked".
pub const DOOR_LOCKED: u8 = 2;

/// One cell as MiniGrid encodes it: `[object, colour, state]`.
pub type Triple = [u8; 3];

/// The triple of an unseen cell.
pub const UNSEEN: Triple = [OBJECT_UNSEEN, 0, 0];
/// The triple of an empty cell.
pub const EMPTY: Triple = [OBJECT_EMPTY, 0, 0];
/// The triple of a wall (MiniGrid's walls are grey).
pub const WALL: Triple = [OBJECT_WALL, Colour::Grey as u8, 0];
/// The triple of the exit (MiniGrid's `Goal`, green).
pub const EXIT: Triple = [OBJECT_GOAL, Colour::Green as u8, 0];

/// MiniGrid's six colours, with MiniGrid's ids as discriminants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Colour {
    Red = 0,
    Green = 1,
    Blue = 2,
    Purple = 3,
    Yellow = 4,
    Grey = 5,
}

impl Colour {
    /// All colours in id order.
    pub const ALL: [Colour; 6] = [
        Colour::Red,
        Colour::Green,
        Colour::Blue,
        Colour::Purple,
        Colour::Yellow,
        Colour::Grey,
    ];

    /// The colour with MiniGrid id `id`, if there is one.
    pub fn from_id(id: u8) -> Option<Colour> {
        Colour::ALL.get(id as usize).copied()
    }

    /// MiniGrid's id of the colour.
    pub fn id(self) -> u8 {
        self as u8
    }

    /// MiniGrid's name of the colour (`COLOR_NAMES`).
    pub fn name(self) -> &'static str {
        match self {
            Colour::Red => "red",
            Colour::Green => "green",
            Colour::Blue => "blue",
            Colour::Purple => "purple",
            Colour::Yellow => "yellow",
            Colour::Grey => "grey",
        }
    }
}

/// The state of one door.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DoorState {
    Open,
    Closed,
    Locked,
}

impl DoorState {
    /// MiniGrid's state id (open 0, closed 1, locked 2).
    pub fn id(self) -> u8 {
        match self {
            DoorState::Open => DOOR_OPEN,
            DoorState::Closed => DOOR_CLOSED,
            DoorState::Locked => DOOR_LOCKED,
        }
    }
}

/// The triple of a door of `colour` in `state`.
pub fn door_triple(colour: Colour, state: DoorState) -> Triple {
    [OBJECT_DOOR, colour.id(), state.id()]
}

/// The triple of a key of `colour`.
pub fn key_triple(colour: Colour) -> Triple {
    [OBJECT_KEY, colour.id(), 0]
}

/// Number of distinct codes ([`triple_code`] is below this).
pub const CODE_COUNT: u8 = 28;

/// The 5-bit code of a triple that can occur in a KeyCorridor view: unseen 0, empty 1, wall 2,
/// exit 3, key of colour c → 4 + c, door of colour c in state s → 10 + 3c + s. `None` for any
/// other triple.
pub fn triple_code(triple: Triple) -> Option<u8> {
    match triple {
        UNSEEN => Some(0),
        EMPTY => Some(1),
        WALL => Some(2),
        EXIT => Some(3),
        [OBJECT_KEY, colour, 0] if colour < 6 => Some(4 + colour),
        [OBJECT_DOOR, colour, state] if colour < 6 && state < 3 => Some(10 + 3 * colour + state),
        _ => None,
    }
}

/// The triple of a code below [`CODE_COUNT`] (the inverse of [`triple_code`]).
pub fn code_triple(code: u8) -> Triple {
    match code {
        0 => UNSEEN,
        1 => EMPTY,
        2 => WALL,
        3 => EXIT,
        4..=9 => [OBJECT_KEY, code - 4, 0],
        10..=27 => [OBJECT_DOOR, (code - 10) / 3, (code - 10) % 3],
        _ => panic!("{code} is not a KeyCorridor cell code"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_a_bijection_onto_the_triples_that_occur() {
        let mut triples = vec![UNSEEN, EMPTY, WALL, EXIT];
        for colour in Colour::ALL {
            triples.push(key_triple(colour));
            for state in [DoorState::Open, DoorState::Closed, DoorState::Locked] {
                triples.push(door_triple(colour, state));
            }
        }
        assert_eq!(triples.len(), CODE_COUNT as usize);
        let mut seen = [false; CODE_COUNT as usize];
        for triple in triples {
            let code = triple_code(triple).expect("every occurring triple has a code");
            assert!(!seen[code as usize], "code {code} used twice");
            seen[code as usize] = true;
            assert_eq!(code_triple(code), triple);
        }
        const { assert!(CODE_COUNT <= 32, "codes must fit in 5 bits") };
    }

    #[test]
    fn triples_outside_keycorridor_have_no_code() {
        assert_eq!(triple_code([OBJECT_BALL, 0, 0]), None);
        assert_eq!(triple_code([OBJECT_WALL, Colour::Red.id(), 0]), None);
        assert_eq!(triple_code([OBJECT_DOOR, 6, 0]), None);
        assert_eq!(triple_code([OBJECT_DOOR, 0, 3]), None);
        assert_eq!(triple_code([OBJECT_KEY, 0, 1]), None);
    }

    #[test]
    fn colour_ids_match_minigrid() {
        for (id, colour) in Colour::ALL.iter().enumerate() {
            assert_eq!(colour.id() as usize, id);
            assert_eq!(Colour::from_id(id as u8), Some(*colour));
        }
        assert_eq!(Colour::from_id(6), None);
        assert_eq!(Colour::Purple.name(), "purple");
    }
}
