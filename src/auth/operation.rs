//! Every operation of both transports, with the role it needs, in one table. REST
//! routes name their handler after it (`routes!` looks the name up when it
//! compiles), gRPC methods name it in their `unary` call, and the metrics label
//! it by [`Operation::name`]: a misspelt operation does not build.

use super::Role;

macro_rules! operations {
    ($($variant:ident $name:literal $access:expr,)*) => {
        /// An operation of the API; its name is the metrics label, the REST
        /// handler's and the OpenAPI operation id.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Operation {
            $($variant),*
        }

        impl Operation {
            pub const ALL: &'static [Operation] = &[$(Operation::$variant),*];

            pub const fn name(self) -> &'static str {
                match self {
                    $(Operation::$variant => $name),*
                }
            }

            /// The role a caller needs; `None` for an operation open to anyone.
            pub const fn required_role(self) -> Option<Role> {
                match self {
                    $(Operation::$variant => $access),*
                }
            }
        }
    };
}

const OPEN: Option<Role> = None;
const VIEWER: Option<Role> = Some(Role::Viewer);
const ROBOT: Option<Role> = Some(Role::Robot);
const ADMIN: Option<Role> = Some(Role::Admin);

operations! {
    // frames, landmarks, queries (both transports)
    BuildSpatiogram "build_spatiogram" VIEWER,
    IngestFrame "ingest_frame" ROBOT,
    CreateLandmark "create_landmark" ROBOT,
    AddAspect "add_aspect" ROBOT,
    Query "query" VIEWER,
    Compare "compare" VIEWER,
    GetLandmark "get_landmark" VIEWER,
    ListLandmarks "list_landmarks" VIEWER,
    ListAspects "list_aspects" VIEWER,
    GetAspect "get_aspect" VIEWER,
    DeleteLandmark "delete_landmark" ADMIN,
    WatchLandmarks "watch_landmarks" VIEWER,
    RecentEvents "recent_events" VIEWER,
    RegisterSensor "register_sensor" ROBOT,
    GetSensor "get_sensor" VIEWER,
    ListSensors "list_sensors" VIEWER,
    // administration (both transports)
    RebuildLandmark "rebuild_landmark" ADMIN,
    DeleteAspect "delete_aspect" ADMIN,
    MoveAspect "move_aspect" ADMIN,
    MergeLandmarks "merge_landmarks" ADMIN,
    Backup "backup" ADMIN,
    Export "export" ADMIN,
    Import "import" ADMIN,
    CreateApiKey "create_api_key" ADMIN,
    ListApiKeys "list_api_keys" ADMIN,
    RevokeApiKey "revoke_api_key" ADMIN,
    WhoAmI "whoami" VIEWER,
    // pictures (REST)
    SpatiogramSvg "spatiogram_svg" VIEWER,
    AspectSpatiogramSvg "aspect_spatiogram_svg" VIEWER,
    SimilarityMatrix "similarity_matrix" VIEWER,
    SimilarityMatrixSvg "similarity_matrix_svg" VIEWER,
    // Open to anyone: the probes, the API's description and its page, and the
    // dashboard's page and files, which carry no data (every API call the pages
    // make needs a key).
    Healthz "healthz" OPEN,
    Readyz "readyz" OPEN,
    MetricsText "metrics_text" OPEN,
    OpenapiJson "openapi_json" OPEN,
    DashboardIndex "dashboard_index" OPEN,
    DashboardAsset "dashboard_asset" OPEN,
    ApiDocsIndex "api_docs_index" OPEN,
    ApiDocsAsset "api_docs_asset" OPEN,
}

impl Operation {
    /// The operation of this name; `None` for a name no operation has. A `const
    /// fn`, so REST's `routes!` resolves its handlers' names when it compiles.
    pub const fn named(name: &str) -> Option<Operation> {
        let mut i = 0;
        while i < Operation::ALL.len() {
            if same(Operation::ALL[i].name(), name) {
                return Some(Operation::ALL[i]);
            }
            i += 1;
        }
        None
    }
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found_again() {
        let mut names: Vec<&str> = Operation::ALL.iter().map(|o| o.name()).collect();
        for op in Operation::ALL {
            assert_eq!(Operation::named(op.name()), Some(*op));
        }
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Operation::ALL.len());
        assert_eq!(Operation::named("something_new"), None);
    }
}
