//! What an apartment is made of: room kinds with their furniture, and the household products
//! that stand on the furniture, each with the attributes the questions ask about.
//!
//! Product names are of the kind household-robot datasets use. Several come in families whose
//! names read alike ("coca cola glass bottle", "coca cola plastic bottle"); the layout places
//! the members of a family in different rooms, so that alike texts mean far-apart goals.

use std::borrow::Cow;

/// A piece of furniture: its footprint in cells (along the wall, away from it), its height in
/// metres, whether objects stand on it, and its surface pattern.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FurnitureKind {
    pub name: &'static str,
    pub length: usize,
    pub depth: usize,
    pub height: f32,
    pub surface: bool,
    pub grey: f32,
    pub pattern: Pattern,
}

/// A texture, as a function of surface coordinates in metres (see `render::shade`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pattern {
    Plain,
    /// Vertical stripes `period` metres apart.
    Stripes {
        period: f32,
    },
    /// Horizontal bands `period` metres apart.
    Bands {
        period: f32,
    },
    /// A checkerboard of `size`-metre squares.
    Checks {
        size: f32,
    },
    /// Bricks `height` metres high and twice as long.
    Bricks {
        height: f32,
    },
    /// Planks `width` metres wide with their seams staggered.
    Planks {
        width: f32,
    },
}

/// A kind of room: its furniture, its wall and floor textures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoomKind {
    pub name: &'static str,
    pub furniture: &'static [FurnitureKind],
    pub wall_grey: f32,
    pub wall: Pattern,
    pub floor_grey: f32,
    pub floor: Pattern,
}

const fn furniture(
    name: &'static str,
    (length, depth): (usize, usize),
    height: f32,
    surface: bool,
    grey: f32,
    pattern: Pattern,
) -> FurnitureKind {
    FurnitureKind { name, length, depth, height, surface, grey, pattern }
}

pub const ROOM_KINDS: [RoomKind; 6] = [
    RoomKind {
        name: "kitchen",
        furniture: &[
            furniture("counter", (3, 1), 0.8, true, 0.62, Pattern::Bands { period: 0.25 }),
            furniture("kitchen table", (2, 1), 0.7, true, 0.45, Pattern::Planks { width: 0.12 }),
            furniture("fridge", (1, 1), 1.9, false, 0.9, Pattern::Bands { period: 0.9 }),
        ],
        wall_grey: 0.78,
        wall: Pattern::Checks { size: 0.15 },
        floor_grey: 0.55,
        floor: Pattern::Checks { size: 0.5 },
    },
    RoomKind {
        name: "living room",
        furniture: &[
            furniture("sofa", (3, 1), 0.8, false, 0.3, Pattern::Stripes { period: 0.5 }),
            furniture("coffee table", (2, 1), 0.5, true, 0.4, Pattern::Planks { width: 0.1 }),
            furniture("bookcase", (2, 1), 1.9, false, 0.35, Pattern::Bands { period: 0.35 }),
            furniture("tv stand", (2, 1), 0.6, true, 0.2, Pattern::Plain),
        ],
        wall_grey: 0.68,
        wall: Pattern::Stripes { period: 0.3 },
        floor_grey: 0.42,
        floor: Pattern::Planks { width: 0.2 },
    },
    RoomKind {
        name: "bedroom",
        furniture: &[
            furniture("bed", (2, 2), 0.55, false, 0.82, Pattern::Stripes { period: 0.2 }),
            furniture("nightstand", (1, 1), 0.6, true, 0.38, Pattern::Bands { period: 0.2 }),
            furniture("dresser", (2, 1), 0.9, true, 0.5, Pattern::Bands { period: 0.3 }),
            furniture("wardrobe", (2, 1), 2.0, false, 0.58, Pattern::Stripes { period: 0.5 }),
        ],
        wall_grey: 0.6,
        wall: Pattern::Plain,
        floor_grey: 0.66,
        floor: Pattern::Planks { width: 0.15 },
    },
    RoomKind {
        name: "bathroom",
        furniture: &[
            furniture("sink counter", (2, 1), 0.85, true, 0.9, Pattern::Plain),
            furniture("bathtub", (3, 1), 0.6, false, 0.95, Pattern::Bands { period: 0.6 }),
            furniture("bathroom shelf", (1, 1), 0.8, true, 0.7, Pattern::Bands { period: 0.2 }),
        ],
        wall_grey: 0.88,
        wall: Pattern::Checks { size: 0.25 },
        floor_grey: 0.5,
        floor: Pattern::Checks { size: 0.25 },
    },
    RoomKind {
        name: "office",
        furniture: &[
            furniture("desk", (2, 1), 0.75, true, 0.35, Pattern::Planks { width: 0.25 }),
            furniture("bookshelf", (2, 1), 1.8, false, 0.25, Pattern::Bands { period: 0.3 }),
            furniture("filing cabinet", (1, 1), 0.9, true, 0.6, Pattern::Bands { period: 0.3 }),
        ],
        wall_grey: 0.52,
        wall: Pattern::Bricks { height: 0.15 },
        floor_grey: 0.35,
        floor: Pattern::Checks { size: 1.0 },
    },
    RoomKind {
        name: "dining room",
        furniture: &[
            furniture("dining table", (3, 2), 0.75, true, 0.3, Pattern::Planks { width: 0.3 }),
            furniture("sideboard", (2, 1), 0.9, true, 0.55, Pattern::Stripes { period: 0.25 }),
            furniture("plant stand", (1, 1), 1.3, false, 0.2, Pattern::Stripes { period: 0.08 }),
        ],
        wall_grey: 0.72,
        wall: Pattern::Bands { period: 0.4 },
        floor_grey: 0.6,
        floor: Pattern::Planks { width: 0.3 },
    },
];

/// The silhouette an object is drawn with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Bottle,
    Can,
    Box,
    Jar,
    Cup,
}

/// A household product: its name (the Object Search goal text) and what questions ask about.
#[derive(Clone, Debug, PartialEq)]
pub struct Product {
    pub name: Cow<'static, str>,
    /// Products of one family have alike names and stand in different rooms.
    pub family: Cow<'static, str>,
    /// What "how many …s" counts: bottle, can, box, jar, mug.
    pub kind: &'static str,
    pub color: &'static str,
    pub material: &'static str,
    pub shape: Shape,
    /// Width and height in metres (drawn larger than life, so that a 48×48 view shows them).
    pub size: (f32, f32),
}

const fn product(
    name: &'static str,
    family: &'static str,
    (kind, shape): (&'static str, Shape),
    color: &'static str,
    material: &'static str,
    size: (f32, f32),
) -> Product {
    Product { name: Cow::Borrowed(name), family: Cow::Borrowed(family), kind, color, material, shape, size }
}

const BOTTLE: (&str, Shape) = ("bottle", Shape::Bottle);
const CAN: (&str, Shape) = ("can", Shape::Can);
const BOX: (&str, Shape) = ("box", Shape::Box);
const JAR: (&str, Shape) = ("jar", Shape::Jar);
const MUG: (&str, Shape) = ("mug", Shape::Cup);

/// The built-in products, in the order Object Search takes its goals from.
pub const PRODUCTS: [Product; 32] = [
    product("coca cola glass bottle", "cola", BOTTLE, "red", "glass", (0.14, 0.42)),
    product("honey bunches of oats", "cereal", BOX, "yellow", "cardboard", (0.3, 0.42)),
    product("tapatio hot sauce", "hot sauce", BOTTLE, "red", "glass", (0.1, 0.3)),
    product("coca cola plastic bottle", "cola", BOTTLE, "red", "plastic", (0.16, 0.46)),
    product("honey nut cheerios", "cereal", BOX, "yellow", "cardboard", (0.28, 0.4)),
    product("cholula hot sauce", "hot sauce", BOTTLE, "orange", "glass", (0.1, 0.28)),
    product("nutella hazelnut spread jar", "spread", JAR, "brown", "glass", (0.16, 0.2)),
    product("pringles original", "pringles", CAN, "red", "cardboard", (0.12, 0.36)),
    product("campbells tomato soup", "soup", CAN, "red", "steel", (0.14, 0.18)),
    product("listerine mouthwash", "mouthwash", BOTTLE, "blue", "plastic", (0.14, 0.36)),
    product("kleenex tissue box", "tissues", BOX, "blue", "cardboard", (0.3, 0.2)),
    product("starbucks coffee mug", "mug", MUG, "white", "ceramic", (0.18, 0.2)),
    product("skippy peanut butter", "spread", JAR, "blue", "plastic", (0.16, 0.22)),
    product("pringles sour cream and onion", "pringles", CAN, "green", "cardboard", (0.12, 0.36)),
    product("campbells chicken noodle soup", "soup", CAN, "red", "steel", (0.14, 0.18)),
    product("head and shoulders shampoo", "shampoo", BOTTLE, "blue", "plastic", (0.14, 0.34)),
    product("colgate toothpaste box", "toothpaste", BOX, "red", "cardboard", (0.3, 0.12)),
    product("clorox bleach bottle", "cleaner", BOTTLE, "white", "plastic", (0.18, 0.4)),
    product("windex glass cleaner", "cleaner", BOTTLE, "blue", "plastic", (0.14, 0.4)),
    product("nature valley granola bars", "bars", BOX, "green", "cardboard", (0.28, 0.22)),
    product("quaker old fashioned oats", "cereal", CAN, "blue", "cardboard", (0.18, 0.32)),
    product("mountain dew soda bottle", "soda", BOTTLE, "green", "plastic", (0.14, 0.44)),
    product("duracell aa batteries", "batteries", BOX, "black", "plastic", (0.2, 0.26)),
    product("red ceramic coffee mug", "mug", MUG, "red", "ceramic", (0.18, 0.2)),
    product("pantene shampoo", "shampoo", BOTTLE, "white", "plastic", (0.14, 0.36)),
    product("arizona green tea can", "soda", CAN, "green", "aluminium", (0.12, 0.26)),
    product("crayola crayons box", "crayons", BOX, "yellow", "cardboard", (0.26, 0.18)),
    product("hersheys chocolate bar", "chocolate", BOX, "brown", "paper", (0.26, 0.1)),
    product("dove beauty bar soap", "soap", BOX, "white", "paper", (0.2, 0.12)),
    product("febreze air freshener", "cleaner", CAN, "blue", "aluminium", (0.12, 0.34)),
    product("jif creamy peanut butter", "spread", JAR, "red", "plastic", (0.16, 0.22)),
    product("diet coke can", "cola", CAN, "silver", "aluminium", (0.12, 0.2)),
];

/// The grey level an object colour renders as.
pub fn grey_of(color: &str) -> f32 {
    match color {
        "white" => 0.95,
        "silver" => 0.75,
        "yellow" => 0.85,
        "orange" => 0.6,
        "green" => 0.45,
        "red" => 0.35,
        "blue" => 0.25,
        "brown" => 0.2,
        "black" => 0.06,
        _ => 0.5,
    }
}
